#pragma once
// One declaration per option. A stage lists its options once, in a .def file of rows
//   GH_OPTION(type, name, default, unit, help)
// (X-macro style, as clang declares its language options in LangOptions.def), and from that list
// come the struct's fields with their defaults, the JSON read and write (the JSON field and the
// config-file key are `name`), the command-line flag (`--name` with '-' for '_'; bools get
// `--name` and `--no-name`) and the help line ("help [unit]", default shown):
//
//   geom/hair_fit_settings.def:
//     GH_OPTION(int, iterations, 500, "steps", "Adam steps")
//     GH_OPTION(double, lr_jacobian, 0.01, "", "Adam learning rate on J")
//   geom/fit_hair.h:
//     struct HairFitSettings {
//     #define GH_OPTIONS_DEF "geom/hair_fit_settings.def"
//     #include "base/option_fields.h"
//     };
//     GH_OPTION_JSON(HairFitSettings)
//
// A stage's .def also holds its GH_STAGE_DEF row, and base/stage.h declares both its options
// struct and its stage struct from it. `unit` is a string ("mm", "px", "" when the value has none)
// or Alias("--flag", "unit") where an older flag spelling is kept for scripts. A group of options
// shared by several lists is a .def of its own that each list #includes (stages/view_options.def
// in render.def and swap.def). A default that holds a comma is written in parentheses.
#include <nlohmann/json.hpp>
#include <string>

namespace gh {

// What a declaration row says about its option besides the type and the default.
struct OptionMeta {
  const char* unit = "";
  const char* alias = nullptr;            // an additional flag spelling, e.g. "--template"
  OptionMeta(const char* u) : unit(u) {}  // NOLINT: a bare string literal is the unit
  OptionMeta(const char* u, const char* a) : unit(u), alias(a) {}
};
inline OptionMeta Alias(const char* flag, const char* unit = "") { return {unit, flag}; }

struct OptionInfo {
  const char* name;  // JSON field, config key and (with '-' for '_') the flag
  OptionMeta meta;
  const char* help;
};

// What a GH_OPTION row becomes in base/option_fields.h: the options struct's field, and a call
// visitor(field, OptionInfo) of VisitOptions (in declaration order, const and non-const).
#define GH_OPTION_FIELD_(type, name, value, unit, help) type name = value;
#define GH_OPTION_VISIT_(type, name, value, unit, help) \
  visitor(self.name, ::gh::OptionInfo{#name, ::gh::OptionMeta(unit), help});

// What the tools' front (tools/common/tool_main.h) needs of a stage, inside the stage's struct:
// its options type, its name (the tool or subcommand) and its one-line summary.
#define GH_STAGE(OptionsType, name, summary) \
  using Options = OptionsType;               \
  static constexpr const char* kName = name; \
  static constexpr const char* kSummary = summary

// Every option as a JSON field.
template <typename Options>
void OptionsToJson(nlohmann::json& j, const Options& options) {
  j = nlohmann::json::object();
  options.VisitOptions([&](const auto& field, const OptionInfo& info) { j[info.name] = field; });
}
// Fields that are present replace the option's value; missing ones keep theirs.
template <typename Options>
void OptionsFromJson(const nlohmann::json& j, Options& options) {
  options.VisitOptions([&](auto& field, const OptionInfo& info) {
    const auto it = j.find(info.name);
    if (it != j.end()) it->get_to(field);
  });
}

// to_json / from_json for nlohmann, found by argument-dependent lookup in the struct's namespace.
#define GH_OPTION_JSON(Type)                                                           \
  inline void to_json(nlohmann::json& j, const Type& o) { ::gh::OptionsToJson(j, o); } \
  inline void from_json(const nlohmann::json& j, Type& o) {                            \
    o = Type{};                                                                        \
    ::gh::OptionsFromJson(j, o);                                                       \
  }

// The flag of a field: `num_views` is `--num-views`.
inline std::string FlagFor(const std::string& field) {
  std::string flag = "--" + field;
  for (char& c : flag) {
    if (c == '_') c = '-';
  }
  return flag;
}

}  // namespace gh
