#pragma once
// Two error channels (as COLMAP): OptionError for a bad option value (names the field), InputError
// for bad input files or data (names the path and the reason). Both map to distinct exit codes.
#include <stdexcept>
#include <string>

namespace gh {

// Exit codes shared by every tool.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,   // an internal failure (a bug or an I/O error while writing)
  kExitUsage = 2,     // bad command line or option value, or a stage not available
  kExitBadInput = 3,  // input files missing, corrupt, or inconsistent
  kExitStopped = 75,  // stopped by a signal after saving its state; --resume goes on (EX_TEMPFAIL)
};

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A bad option value: the message starts with the option's name.
class OptionError : public Error {
 public:
  OptionError(const std::string& field, const std::string& reason)
      : Error("option '" + field + "' " + reason), field_(field) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// Bad input: the message starts with the path.
class InputError : public Error {
 public:
  InputError(const std::string& path, const std::string& reason)
      : Error(path + ": " + reason), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// A run stopped on request (SIGTERM, SIGUSR1, SIGINT: a scheduler's preemption or time-limit
// warning) after it saved what a rerun resumes from.
class StoppedError : public Error {
 public:
  using Error::Error;
};

}  // namespace gh

// Checks an option inside an Options::Check(); `field` is the option's name as the user types it.
#define GH_CHECK_OPTION(cond, field, reason)                 \
  do {                                                       \
    if (!(cond)) throw ::gh::OptionError((field), (reason)); \
  } while (0)
