#pragma once
// The shared front of every tool: the flags of a stage's options (from their one declaration, see
// base/options.h), an optional --config file (JSON or INI) whose values replace defaults and are
// replaced by flags given on the command line, Options::Check(), the stage's Run(), and the
// mapping of errors to exit codes.
//
// A stage is a struct with `using Options`, `kName`, `kSummary` and `static void Run(const
// Options&)` (libcore/stages/). A stage may also have `static std::string FindProfile(const
// std::string& name)`: its options' `profile` then names a config file merged under --config.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "base/config.h"
#include "base/error.h"
#include "base/options.h"
#include "io/runrecord.h"

namespace gh::tool {

template <typename T>
struct IsVector : std::false_type {};
template <typename T>
struct IsVector<std::vector<T>> : std::true_type {};

// CLI11 (2.1) names a negated flag `--no-x{false}` in the help; the help names it `--no-x`.
class HelpFormatter : public CLI::Formatter {
 public:
  std::string make_option_name(const CLI::Option* opt, bool is_positional) const override {
    static const std::string kNegated = "{false}";
    std::string name = CLI::Formatter::make_option_name(opt, is_positional);
    for (size_t at; (at = name.find(kNegated)) != std::string::npos;)
      name.erase(at, kNegated.size());
    return name;
  }
};

// Adds one flag per option of `options` to `app`.
template <typename Options>
void AddOptionFlags(CLI::App* app, Options& options) {
  options.VisitOptions([app](auto& field, const OptionInfo& info) {
    using Field = std::decay_t<decltype(field)>;
    const std::string flag = FlagFor(info.name);
    std::string names = flag;
    if (info.meta.alias) names = std::string(info.meta.alias) + "," + flag;
    std::string help = info.help;
    if (*info.meta.unit) help += std::string(" [") + info.meta.unit + "]";
    if constexpr (std::is_same_v<Field, bool>) {
      help += field ? " (on; --no-" + flag.substr(2) + " turns it off)" : " (off)";
      app->add_flag(names + ",!--no-" + flag.substr(2), field, help);
    } else if constexpr (IsVector<Field>::value) {
      app->add_option(names, field, help)->expected(1, -1)->capture_default_str();
    } else {
      app->add_option(names, field, help)->capture_default_str();
    }
  });
}

// A stage (the whole tool, or one subcommand) with its options.
class StageBase {
 public:
  virtual ~StageBase() = default;
  virtual void Finalise(const std::string& config_path) = 0;  // config merge, then Check()
  virtual void Run() = 0;
  CLI::App* app = nullptr;
};

template <typename S, typename = void>
struct HasProfiles : std::false_type {};
template <typename S>
struct HasProfiles<S, std::void_t<decltype(S::FindProfile(std::string()))>> : std::true_type {};

template <typename S>
class Stage : public StageBase {
 public:
  using Options = typename S::Options;
  explicit Stage(CLI::App* a) {
    app = a;
    AddOptionFlags(app, options);
  }

  void Finalise(const std::string& config_path) override {
    Json current = options;
    std::vector<std::string> files;
    if constexpr (HasProfiles<S>::value) {
      if (!options.profile.empty()) files.push_back(S::FindProfile(options.profile));
    }
    if (!config_path.empty()) files.push_back(config_path);
    for (const std::string& path : files) {
      const Json config = ReadConfigFile(path);
      Json filtered = Json::object();
      for (auto it = config.begin(); it != config.end(); ++it) {
        const CLI::Option* opt = app->get_option_no_throw(FlagFor(it.key()));
        if (opt && opt->count() > 0) continue;  // the command line wins
        filtered[it.key()] = it.value();
      }
      MergeConfig(current, filtered, path);
    }
    options = current.get<Options>();
    options.Check();
  }
  void Run() override { S::Run(options); }

 private:
  Options options;
};

// LibTorch's errors append a C++ backtrace ("Exception raised from ... frame #0 ..."): one line
// naming the file and the reason is what a user needs.
inline std::string WithoutBacktrace(const std::string& what) {
  const auto cut = what.find("\nException raised from");
  return cut == std::string::npos ? what : what.substr(0, cut);
}

// Runs `call` and maps what it throws to the tools' exit codes, printing one line.
template <typename Call>
int Guarded(Call&& call) {
  const auto fail = [](const char* prefix, const std::exception& e, int code) {
    std::fprintf(stderr, "%s: %s\n", prefix, WithoutBacktrace(e.what()).c_str());
    return code;
  };
  try {
    call();
  } catch (const StoppedError& e) {
    return fail("stopped", e, kExitStopped);
  } catch (const OptionError& e) {
    return fail("error", e, kExitUsage);
  } catch (const InputError& e) {
    return fail("error", e, kExitBadInput);
  } catch (const std::exception& e) {
    return fail("error", e, kExitFailure);
  }
  return kExitOk;
}

// Parses argv, finds the stage that was selected, runs it. Returns the process exit code.
inline int RunStages(CLI::App& app, std::vector<std::unique_ptr<StageBase>>& stages, int argc,
                     char** argv) {
  io::SetCommandLine(argc, argv);
  std::string config_path;
  app.add_option("--config", config_path,
                 "config file (JSON object or INI key = value) with option values; flags win");
  app.set_version_flag("--version", std::string(io::Version()));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  StageBase* selected = nullptr;
  for (auto& stage : stages) {
    if (stage->app == &app || stage->app->parsed()) selected = stage.get();
  }
  if (!selected) {
    std::fprintf(stderr, "%s: no subcommand given\n%s", app.get_name().c_str(), app.help().c_str());
    return kExitUsage;
  }
  // A config file or profile that cannot be merged is a usage error, unless it cannot be read.
  try {
    selected->Finalise(config_path);
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitUsage;
  }
  return Guarded([&] { selected->Run(); });
}

// The whole tool is one stage: `tool --flag ...`.
template <typename S>
int Main(int argc, char** argv) {
  CLI::App app{S::kSummary, S::kName};
  app.formatter(std::make_shared<HelpFormatter>());
  std::vector<std::unique_ptr<StageBase>> stages;
  stages.push_back(std::make_unique<Stage<S>>(&app));
  return RunStages(app, stages, argc, argv);
}

// A tool of several stages, one subcommand each: `tool <stage> --flag ...`.
template <typename... S>
int MainWithSubcommands(const char* name, const char* summary, int argc, char** argv) {
  CLI::App app{summary, name};
  app.formatter(std::make_shared<HelpFormatter>());  // before add_subcommand, which copies it
  app.require_subcommand(1);
  std::vector<std::unique_ptr<StageBase>> stages;
  (stages.push_back(std::make_unique<Stage<S>>(app.add_subcommand(S::kName, S::kSummary))), ...);
  return RunStages(app, stages, argc, argv);
}

}  // namespace gh::tool
