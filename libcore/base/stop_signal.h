#pragma once
// Graceful stops for long runs under a scheduler: Slurm sends SIGTERM before it preempts, requeues
// or cancels a job (then SIGKILL after KillWait), and the signal asked for with `--signal` (SIGUSR1
// in our job scripts) before the time limit. A run that holds a StopSignalScope checks StopSignal()
// between steps, saves its state and exits with kExitStopped.
#include <csignal>

namespace gh {

// While alive, SIGTERM, SIGUSR1 and SIGINT set the stop flag instead of ending the process (a
// second SIGINT ends it at once, as users expect of Ctrl-C); the previous handlers come back after.
class StopSignalScope {
 public:
  StopSignalScope();
  ~StopSignalScope();
  StopSignalScope(const StopSignalScope&) = delete;
  StopSignalScope& operator=(const StopSignalScope&) = delete;

 private:
  struct sigaction previous_[3];
};

// The first stop signal received in the current scope, 0 if none.
int StopSignal();
// "SIGTERM", "SIGUSR1", ...
const char* StopSignalName(int signal);

}  // namespace gh
