#include "base/log.h"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdarg>
#include <fstream>
#include <mutex>

namespace gh {

namespace {
std::atomic<bool> g_quiet{false};
std::mutex g_log_mutex;

void VLog(const char* prefix, const char* fmt, va_list args) {
  std::lock_guard<std::mutex> lock(g_log_mutex);
  std::fputs(prefix, stderr);
  std::vfprintf(stderr, fmt, args);
  std::fputc('\n', stderr);
  std::fflush(stderr);
}
}  // namespace

void SetQuiet(bool quiet) { g_quiet = quiet; }
bool StderrIsTty() { return isatty(fileno(stderr)) != 0; }

void LogHeading(const std::string& title) {
  if (g_quiet) return;
  std::lock_guard<std::mutex> lock(g_log_mutex);
  std::fprintf(stderr, "\n=== %s ===\n", title.c_str());
  std::fflush(stderr);
}

void LogInfo(const char* fmt, ...) {
  if (g_quiet) return;
  va_list args;
  va_start(args, fmt);
  VLog("", fmt, args);
  va_end(args);
}

void LogWarn(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  VLog("warning: ", fmt, args);
  va_end(args);
}

double Timer::Seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string FormatDuration(double seconds) {
  char buf[64];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 60) {
    std::snprintf(buf, sizeof(buf), "%.1fs", seconds);
  } else if (seconds < 3600) {
    const int s = static_cast<int>(seconds + 0.5);
    std::snprintf(buf, sizeof(buf), "%dm%02ds", s / 60, s % 60);
  } else {
    const int s = static_cast<int>(seconds + 0.5);
    std::snprintf(buf, sizeof(buf), "%dh%02dm%02ds", s / 3600, (s / 60) % 60, s % 60);
  }
  return buf;
}

Progress::Progress(std::string label, long total)
    : label_(std::move(label)), total_(total < 0 ? 0 : total), tty_(StderrIsTty()) {}

Progress::~Progress() {
  if (!finished_ && done_ > 0) Finish();
}

void Progress::Step(long n) {
  std::lock_guard<std::mutex> lock(g_log_mutex);
  done_ += n;
  if (g_quiet) return;
  const double now = timer_.Seconds();
  if (tty_) {
    if (now - last_draw_ >= 0.1 || done_ >= total_) {
      last_draw_ = now;
      Print(false);
    }
  } else {
    // Plain lines about every 10%, so logs stay short.
    const long bucket = total_ > 0 ? (done_ * 10) / total_ : done_;
    if (bucket != last_plain_) {
      last_plain_ = bucket;
      Print(false);
    }
  }
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(g_log_mutex);
  if (finished_) return;
  finished_ = true;
  if (g_quiet) return;
  Print(true);
}

void Progress::Print(bool final_line) {
  const double elapsed = timer_.Seconds();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  const double eta = (rate > 0 && total_ > done_) ? (total_ - done_) / rate : 0.0;
  if (tty_) {
    const int width = 30;
    const int filled =
        total_ > 0 ? static_cast<int>(width * std::min(1.0, double(done_) / total_)) : 0;
    std::string bar(filled, '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%ld/%ld] [%s] %s %s\033[K", label_.c_str(), done_, total_,
                 bar.c_str(), final_line ? "elapsed" : "ETA",
                 FormatDuration(final_line ? elapsed : eta).c_str());
    if (final_line) std::fputc('\n', stderr);
  } else {
    if (final_line) {
      std::fprintf(stderr, "%s [%ld/%ld] done in %s\n", label_.c_str(), done_, total_,
                   FormatDuration(elapsed).c_str());
    } else {
      std::fprintf(stderr, "%s [%ld/%ld] ETA %s\n", label_.c_str(), done_, total_,
                   FormatDuration(eta).c_str());
    }
  }
  std::fflush(stderr);
}

double PeakRssMb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0.0;
}

}  // namespace gh
