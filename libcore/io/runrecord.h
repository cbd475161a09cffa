#pragma once
// Run records: what a tool ran with, written next to its outputs so any result can be traced back.
#include <string>
#include <vector>

#include "base/fileio.h"

namespace gh::io {

// The command line of this process, set by each tool's main (used in run records).
void SetCommandLine(int argc, char** argv);
const std::vector<std::string>& CommandLine();

// Writes `<dir>/<tool>.run.json`: {"format": "3dgh.run" (io::kRunRecordFormat), tool, version,
// command_line, options, started_utc, host}. Atomic.
void WriteRunRecord(const fs::path& dir, const std::string& tool, const Json& options);

std::string NowUtcIso8601();
// This machine's host name ("?" when it cannot be read).
std::string HostName();
const char* Version();

}  // namespace gh::io
