#pragma once
// Logging for every stage: "=== Heading ===" sections, plain info lines, [i/N] progress with an ETA
// bar on a TTY and plain lines in logs, and the elapsed time at the end.
#include <chrono>
#include <cstdio>
#include <string>

namespace gh {

void LogHeading(const std::string& title);  // "=== title ===" on stderr
void LogInfo(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void LogWarn(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void SetQuiet(bool quiet);  // silences LogInfo and progress (tests)
bool StderrIsTty();

// Wall-clock timer.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  double Seconds() const;
  void Restart() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

std::string FormatDuration(double seconds);  // "1h02m03s", "4m05s", "12.3s"
// Peak resident memory of this process so far (VmHWM), in MB; 0 where /proc is not there.
double PeakRssMb();

// Progress over `total` items. On a TTY a redrawn bar with ETA throttled to 100 ms; otherwise a
// plain "[i/N] label ... ETA" line about every 10% (and at the end). Thread-safe Step().
class Progress {
 public:
  Progress(std::string label, long total);
  ~Progress();
  void Step(long n = 1);  // n items finished
  void Finish();          // prints the final line with the elapsed time

 private:
  void Print(bool final_line);
  std::string label_;
  long total_;
  long done_ = 0;
  long last_plain_ = -1;
  Timer timer_;
  double last_draw_ = -1.0;
  bool tty_;
  bool finished_ = false;
};

}  // namespace gh
