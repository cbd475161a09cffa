#pragma once
// Graceful stops for long runs under a scheduler: Slurm sends SIGTERM before it preempts, requeues
// or cancels a job (then SIGKILL after KillWait), and the signal asked for with `--signal` (SIGUSR1
// in our job scripts) before the time limit. A run that installs these handlers checks
// StopSignal() between steps, saves its state and exits with kExitStopped.
namespace gh {

// Catches SIGTERM, SIGUSR1 and SIGINT (a second SIGINT kills at once, as users expect of Ctrl-C).
void InstallStopSignalHandlers();
// The first stop signal received since the handlers were installed, 0 if none.
int StopSignal();
// "SIGTERM", "SIGUSR1", ...
const char* StopSignalName(int signal);

}  // namespace gh
