#include "io/seed_pairs.h"

#include <sstream>

#include "base/error.h"
#include "base/fileio.h"

namespace gh::io {

std::vector<SeedPair> ParseSeedPairs(const std::string& text, const std::string& source) {
  std::vector<SeedPair> pairs;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    std::istringstream ls(line);
    long long a = -1, b = -1;
    std::string rest;
    if (!(ls >> a >> b) || (ls >> rest) || a < 0 || b < 0 || a > 4294967295LL || b > 4294967295LL) {
      throw InputError(source, "line " + std::to_string(line_no) +
                                   ": expected 'face_seed hair_seed' (two seeds), got '" + line +
                                   "'");
    }
    pairs.emplace_back(static_cast<uint32_t>(a), static_cast<uint32_t>(b));
  }
  if (pairs.empty()) throw InputError(source, "no pairs in file");
  return pairs;
}

std::vector<SeedPair> ReadSeedPairs(const std::string& path) {
  return ParseSeedPairs(ReadText(path), path);
}

}  // namespace gh::io
