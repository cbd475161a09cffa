#pragma once
// numpy.random.RandomState reproduced bit for bit (MT19937, legacy double, polar Box-Muller gauss),
// so seed lists mean the same latents as EG3D / PanoHead generation scripts.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace gh {

class NumpyRandomState {
 public:
  explicit NumpyRandomState(uint32_t seed) : mt_(seed) {}
  double RandomSample();  // numpy random_sample(): 53-bit double in [0, 1)
  double Randn();         // numpy randn(): standard normal, legacy polar method
 private:
  std::mt19937 mt_;
  bool has_gauss_ = false;
  double gauss_ = 0.0;
};

constexpr int kLatentDim = 512;
// z = numpy.random.RandomState(seed).randn(dim), in float64 as numpy returns it.
std::vector<double> LatentFromSeed(uint32_t seed, int dim = kLatentDim);

// Parses "0-99,120,200-202" into seeds in the given order; throws OptionError on bad syntax,
// descending ranges, or values outside [0, 2^32 - 1].
std::vector<uint32_t> ParseSeedList(const std::string& text, const std::string& field = "seeds");

}  // namespace gh
