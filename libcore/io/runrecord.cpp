#include "io/runrecord.h"

#include <unistd.h>

#include <ctime>

#include "base/version.h"
#include "io/formats.h"

namespace gh::io {

namespace {
std::vector<std::string>& CommandLineStorage() {
  static std::vector<std::string> args;
  return args;
}
}  // namespace

void SetCommandLine(int argc, char** argv) {
  auto& args = CommandLineStorage();
  args.assign(argv, argv + argc);
}

const std::vector<std::string>& CommandLine() { return CommandLineStorage(); }

const char* Version() { return GH_VERSION; }

std::string NowUtcIso8601() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void WriteRunRecord(const fs::path& dir, const std::string& tool, const Json& options) {
  Json record = MakeManifest(kRunRecordFormat);
  record["tool"] = tool;
  record["version"] = 1;
  record["software_version"] = GH_VERSION;
  record["command_line"] = CommandLine();
  record["options"] = options;
  record["started_utc"] = NowUtcIso8601();
  record["host"] = HostName();
  WriteJsonAtomic(dir / (tool + ".run.json"), record);
}

std::string HostName() {
  char name[256] = {};
  return gethostname(name, sizeof(name) - 1) == 0 ? std::string(name) : std::string("?");
}

}  // namespace gh::io
