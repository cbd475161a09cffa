#pragma once
// Options from a config file (JSON object or INI "key = value" lines, '#' or ';' comments,
// optional [section] headers that are ignored) merged under the command line: values from the file
// replace defaults, flags given on the command line replace the file.
#include <string>

#include "base/fileio.h"

namespace gh {

// Parses a JSON or INI config file into a flat JSON object. INI values are typed: true/false,
// numbers, otherwise strings. Throws InputError naming the path and line.
Json ReadConfigFile(const fs::path& path);

// Returns the value of "--config FILE" / "--config=FILE" in argv, or "" when absent.
std::string FindConfigArg(int argc, char** argv);

// Merges `config` into the JSON of an options struct: every key must exist in `options_json`
// (an unknown key is an error naming it), with a compatible type.
void MergeConfig(Json& options_json, const Json& config, const std::string& source);

}  // namespace gh
