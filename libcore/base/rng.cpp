#include "base/rng.h"

#include <cmath>
#include <limits>

#include "base/error.h"

namespace gh {

double NumpyRandomState::RandomSample() {
  const uint32_t a = mt_() >> 5;
  const uint32_t b = mt_() >> 6;
  return (a * 67108864.0 + b) / 9007199254740992.0;
}

double NumpyRandomState::Randn() {
  if (has_gauss_) {
    has_gauss_ = false;
    return gauss_;
  }
  double x1, x2, r2;
  do {
    x1 = 2.0 * RandomSample() - 1.0;
    x2 = 2.0 * RandomSample() - 1.0;
    r2 = x1 * x1 + x2 * x2;
  } while (r2 >= 1.0 || r2 == 0.0);
  const double f = std::sqrt(-2.0 * std::log(r2) / r2);
  gauss_ = f * x1;
  has_gauss_ = true;
  return f * x2;
}

std::vector<double> LatentFromSeed(uint32_t seed, int dim) {
  NumpyRandomState rs(seed);
  std::vector<double> z(dim);
  for (double& v : z) v = rs.Randn();
  return z;
}

namespace {
uint32_t ParseSeed(const std::string& s, const std::string& field) {
  if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos) {
    throw OptionError(field, "has a bad seed '" + s + "' (expected a non-negative integer)");
  }
  if (s.size() > 10) throw OptionError(field, "seed '" + s + "' is larger than 2^32 - 1");
  const unsigned long long v = std::stoull(s);
  if (v > std::numeric_limits<uint32_t>::max()) {
    throw OptionError(field, "seed '" + s + "' is larger than 2^32 - 1");
  }
  return static_cast<uint32_t>(v);
}
}  // namespace

std::vector<uint32_t> ParseSeedList(const std::string& text, const std::string& field) {
  std::vector<uint32_t> seeds;
  if (text.empty()) throw OptionError(field, "is empty (expected e.g. 0-99,120)");
  size_t start = 0;
  while (start <= text.size()) {
    size_t comma = text.find(',', start);
    if (comma == std::string::npos) comma = text.size();
    std::string part = text.substr(start, comma - start);
    part.erase(0, part.find_first_not_of(" "));
    part.erase(part.find_last_not_of(" ") + 1);
    if (part.empty()) throw OptionError(field, "has an empty item in '" + text + "'");
    const size_t dash = part.find('-');
    if (dash == std::string::npos) {
      seeds.push_back(ParseSeed(part, field));
    } else {
      const uint32_t lo = ParseSeed(part.substr(0, dash), field);
      const uint32_t hi = ParseSeed(part.substr(dash + 1), field);
      if (hi < lo) throw OptionError(field, "has a descending range '" + part + "'");
      if (hi - lo > 100000000u) throw OptionError(field, "range '" + part + "' is too long");
      for (uint64_t s = lo; s <= hi; ++s) seeds.push_back(static_cast<uint32_t>(s));
    }
    start = comma + 1;
    if (comma == text.size()) break;
  }
  return seeds;
}

}  // namespace gh
