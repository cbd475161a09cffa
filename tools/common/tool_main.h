#pragma once
// The shared front of every tool: CLI11 parsing, an optional --config file (JSON or INI) whose
// values replace defaults and are replaced by flags given on the command line, Options::Check(),
// the call into libcore, and the mapping of errors to exit codes.
//
// Flags are named after the options' JSON fields: field `num_views` is flag `--num-views`.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "base/config.h"
#include "base/error.h"
#include "base/log.h"
#include "base/runrecord.h"

namespace gh::tool {

inline std::string FlagFor(const std::string& field) {
  std::string flag = "--" + field;
  for (char& c : flag) {
    if (c == '_') c = '-';
  }
  return flag;
}

// A stage (the whole tool, or one subcommand) with its options struct.
class StageBase {
 public:
  virtual ~StageBase() = default;
  virtual void Finalise(const std::string& config_path) = 0;  // config merge, then Check()
  virtual void Run() = 0;
  CLI::App* app = nullptr;
};

template <typename Options>
class Stage : public StageBase {
 public:
  using RunFn = std::function<void(const Options&)>;
  Stage(CLI::App* a, RunFn run) : run_(std::move(run)) { app = a; }
  Options options;

  void Finalise(const std::string& config_path) override {
    if (!config_path.empty()) {
      Json config = ReadConfigFile(config_path);
      Json current = options;
      Json filtered = Json::object();
      for (auto it = config.begin(); it != config.end(); ++it) {
        const CLI::Option* opt = app->get_option_no_throw(FlagFor(it.key()));
        if (opt && opt->count() > 0) continue;  // the command line wins
        filtered[it.key()] = it.value();
      }
      MergeConfig(current, filtered, config_path);
      options = current.get<Options>();
    }
    options.Check();
  }
  void Run() override { run_(options); }

 private:
  RunFn run_;
};

// LibTorch's errors append a C++ backtrace ("Exception raised from ... frame #0 ..."): one line
// naming the file and the reason is what a user needs.
inline std::string WithoutBacktrace(const std::string& what) {
  const auto cut = what.find("\nException raised from");
  return cut == std::string::npos ? what : what.substr(0, cut);
}

// Parses argv, finds the stage that was selected, runs it. Returns the process exit code.
inline int Main(CLI::App& app, std::vector<std::unique_ptr<StageBase>>& stages, int argc,
                char** argv) {
  SetCommandLine(argc, argv);
  std::string config_path;
  app.add_option("--config", config_path,
                 "config file (JSON object or INI key = value) with option values; flags win");
  app.set_version_flag("--version", std::string(Version()));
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
  try {
    selected->Finalise(config_path);
  } catch (const OptionError& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitUsage;
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitBadInput;
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitUsage;
  }
  try {
    selected->Run();
  } catch (const StoppedError& e) {
    std::fprintf(stderr, "stopped: %s\n", e.what());
    return kExitStopped;
  } catch (const OptionError& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitUsage;
  } catch (const InputError& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", WithoutBacktrace(e.what()).c_str());
    return kExitFailure;
  }
  return kExitOk;
}

template <typename Options>
Stage<Options>* AddStage(CLI::App* app, std::vector<std::unique_ptr<StageBase>>& stages,
                         typename Stage<Options>::RunFn run) {
  auto stage = std::make_unique<Stage<Options>>(app, std::move(run));
  auto* raw = stage.get();
  stages.push_back(std::move(stage));
  return raw;
}

// A stage that is not built yet: prints a clear message and exits 2.
inline int NotAvailable(const char* tool, const char* issue) {
  std::fprintf(stderr, "%s: not available yet (%s). See README.md for the stages built so far.\n",
               tool, issue);
  return kExitUsage;
}

}  // namespace gh::tool
