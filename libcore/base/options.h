#pragma once
// One declaration per option. A stage lists its options once, as an X-macro of rows
//   X(type, name, default, unit, help)
// and from that list come the struct's fields with their defaults, the JSON read and write (the
// JSON field and the config-file key are `name`), the command-line flag (`--name` with '-' for
// '_'; bools get `--name` and `--no-name`) and the help line ("help [unit]", default shown):
//
//   #define GH_FIT_HAIR_OPTIONS(X) X(std::string, capture, "", "", "capture folder")
//                                   X(int, iterations, 500, "steps", "Adam steps")
// (one row per line, each ending in a backslash)
//   struct FitHairOptions {
//     GH_OPTION_FIELDS(GH_FIT_HAIR_OPTIONS)
//     void Check() const;
//   };
//   GH_OPTION_JSON(FitHairOptions)
//
// `unit` is a string ("mm", "px", "" when the value has none) or Alias("--flag", "unit") where an
// older flag spelling is kept for scripts. A group of options shared by several stages is one
// X-macro that each stage's list expands (GH_VIEW_OPTIONS in render and swap). A default that
// holds a comma is written in parentheses.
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

// The options struct's fields and VisitOptions(visitor), which calls visitor(field, OptionInfo)
// once per option in declaration order (const and non-const).
#define GH_OPTION_FIELD_(type, name, value, unit, help) type name = value;
#define GH_OPTION_VISIT_(type, name, value, unit, help) \
  visitor(name, ::gh::OptionInfo{#name, ::gh::OptionMeta(unit), help});
#define GH_OPTION_FIELDS(LIST)                 \
  LIST(GH_OPTION_FIELD_)                       \
  template <typename Visitor>                  \
  void VisitOptions(Visitor&& visitor) {       \
    LIST(GH_OPTION_VISIT_)                     \
  }                                            \
  template <typename Visitor>                  \
  void VisitOptions(Visitor&& visitor) const { \
    LIST(GH_OPTION_VISIT_)                     \
  }

// A stage's options struct from its option list, with its Check() (OptionError naming the field),
// and its JSON.
#define GH_OPTIONS_STRUCT(Type, LIST) \
  struct Type {                       \
    GH_OPTION_FIELDS(LIST)            \
    void Check() const;               \
  };                                  \
  GH_OPTION_JSON(Type)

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
