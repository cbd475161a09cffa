#pragma once
// A file of seed pairs for batch swaps: one "face_seed hair_seed" pair per line; blank lines and
// lines starting with '#' are skipped.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace gh::io {

using SeedPair = std::pair<uint32_t, uint32_t>;  // (face seed, hair seed)

// Parses the text of a pairs file; InputError naming `source`, the line and the reason.
std::vector<SeedPair> ParseSeedPairs(const std::string& text, const std::string& source);
// Reads and parses a pairs file.
std::vector<SeedPair> ReadSeedPairs(const std::string& path);

}  // namespace gh::io
