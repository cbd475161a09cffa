#include "model/sampling.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include "base/error.h"
#include "model/data.h"
#include "model/losses.h"

namespace gh::model {

std::vector<Rgb> SubjectHairColours(const io::Dataset& dataset, int resolution, int threads,
                                    int min_pixels) {
  if (!dataset.has_segs) {
    throw InputError(dataset.root, "hair colour balance needs the data set's segmentations");
  }
  const size_t subjects = static_cast<size_t>(dataset.num_latents);
  std::vector<Rgb> sums(subjects, Rgb{0.0, 0.0, 0.0});
  std::vector<int64_t> pixels(subjects, 0);
  std::mutex mutex;
  std::atomic<size_t> next{0};
  std::exception_ptr error;
  auto work = [&] {
    for (size_t i; (i = next++) < dataset.entries.size();) {
      try {
        torch::Tensor rgb, mask, seg;
        LoadEntry(dataset, static_cast<int>(i), resolution, &rgb, &mask, &seg);
        auto hair = (seg == 2).to(torch::kDouble);
        auto sum = (rgb.to(torch::kDouble) * hair.unsqueeze(0)).sum({1, 2});
        const int64_t n = hair.sum().item<int64_t>();
        const int row = dataset.entries[i].latent_row;
        std::lock_guard<std::mutex> lock(mutex);
        for (int c = 0; c < 3; ++c) sums[row][c] += sum[c].item<double>();
        pixels[row] += n;
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        next = dataset.entries.size();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::max(1, threads); ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  std::vector<Rgb> colours(subjects);
  for (size_t s = 0; s < subjects; ++s) {
    for (int c = 0; c < 3; ++c) {
      colours[s][c] = pixels[s] >= min_pixels ? sums[s][c] / static_cast<double>(pixels[s])
                                              : std::numeric_limits<double>::quiet_NaN();
    }
  }
  return colours;
}

namespace {

bool Finite(const Rgb& c) {
  return std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]);
}

// Kernel density of each colour among the finite ones, from a histogram of bin width bandwidth / 2
// over [0, 1]^3 (colours clamped into it): each colour sums the bins within 3 bandwidths, so a
// data set of any size costs its size times a constant.
std::vector<double> Densities(const std::vector<Rgb>& colours, double bandwidth) {
  const double bin = bandwidth / 2.0;
  const int bins = static_cast<int>(std::ceil(1.0 / bin)) + 1;
  auto index = [&](double v) { return std::clamp(static_cast<int>(v / bin), 0, bins - 1); };
  std::vector<double> counts(static_cast<size_t>(bins) * bins * bins, 0.0);
  for (const Rgb& c : colours) {
    if (!Finite(c)) continue;
    counts[(static_cast<size_t>(index(c[0])) * bins + index(c[1])) * bins + index(c[2])] += 1.0;
  }
  const int reach = static_cast<int>(std::ceil(3.0 * bandwidth / bin));
  std::vector<double> density(colours.size(), std::numeric_limits<double>::quiet_NaN());
  for (size_t s = 0; s < colours.size(); ++s) {
    const Rgb& c = colours[s];
    if (!Finite(c)) continue;
    const int i0 = index(c[0]), i1 = index(c[1]), i2 = index(c[2]);
    double sum = 0.0;
    for (int a = std::max(0, i0 - reach); a <= std::min(bins - 1, i0 + reach); ++a) {
      for (int b = std::max(0, i1 - reach); b <= std::min(bins - 1, i1 + reach); ++b) {
        for (int d = std::max(0, i2 - reach); d <= std::min(bins - 1, i2 + reach); ++d) {
          const double n = counts[(static_cast<size_t>(a) * bins + b) * bins + d];
          if (n == 0.0) continue;
          const double da = (a + 0.5) * bin - c[0], db = (b + 0.5) * bin - c[1],
                       dd = (d + 0.5) * bin - c[2];
          sum += n * std::exp(-(da * da + db * db + dd * dd) / (2.0 * bandwidth * bandwidth));
        }
      }
    }
    density[s] = sum;
  }
  return density;
}

}  // namespace

std::vector<double> RarityWeights(const std::vector<Rgb>& colours, double bandwidth,
                                  double exponent, double max_ratio) {
  if (!(bandwidth >= 0.02 && bandwidth <= 1.0))
    throw Error("RarityWeights: bandwidth outside [0.02, 1]");
  if (!(exponent >= 0.0) || !(max_ratio >= 1.0)) throw Error("RarityWeights: bad exponent or cap");
  std::vector<double> weights(colours.size(), 1.0);
  if (exponent == 0.0 || colours.empty()) return weights;
  const std::vector<double> density = Densities(colours, bandwidth);
  std::vector<double> finite;
  for (size_t s = 0; s < colours.size(); ++s) {
    // Every finite colour counts itself, so its density is positive.
    if (std::isfinite(density[s])) finite.push_back(weights[s] = std::pow(density[s], -exponent));
  }
  if (finite.empty()) return weights;
  std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
  const double median = finite[finite.size() / 2];
  double total = 0.0;
  for (size_t s = 0; s < colours.size(); ++s) {
    weights[s] = std::isfinite(density[s]) ? std::min(weights[s], max_ratio * median) : median;
    total += weights[s];
  }
  for (double& w : weights) w *= static_cast<double>(weights.size()) / total;
  return weights;
}

std::vector<double> EntryWeights(const io::Dataset& dataset, const std::vector<double>& subject) {
  std::vector<double> weights(dataset.entries.size());
  for (size_t i = 0; i < weights.size(); ++i) {
    weights[i] = subject.at(static_cast<size_t>(dataset.entries[i].latent_row));
  }
  return weights;
}

std::vector<double> CumulativeWeights(const std::vector<double>& weights) {
  std::vector<double> cumulative(weights.size());
  double sum = 0.0;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (!(weights[i] >= 0.0) || !std::isfinite(weights[i])) {
      throw Error("CumulativeWeights: weight " + std::to_string(i) + " is not finite and >= 0");
    }
    cumulative[i] = sum += weights[i];
  }
  if (!(sum > 0.0)) throw Error("CumulativeWeights: all weights are 0");
  return cumulative;
}

std::vector<double> HairColourBalanceDraw(const io::Dataset& dataset, int resolution,
                                          double exponent, double bandwidth, int threads,
                                          std::string* summary) {
  const std::vector<Rgb> colours =
      SubjectHairColours(dataset, resolution, threads, static_cast<int>(kMinColourRegionPixels));
  const std::vector<double> subject = RarityWeights(colours, bandwidth, exponent, kBalanceMaxRatio);
  // Subjects that have entries, by weight; the rarest tenth's share of the draws.
  std::vector<double> views(subject.size(), 0.0);
  for (const io::DatasetEntry& e : dataset.entries) views.at(e.latent_row) += 1.0;
  std::vector<std::pair<double, double>> drawn;  // weight, share of the draws
  double total = 0.0;
  for (size_t s = 0; s < subject.size(); ++s) {
    if (views[s] > 0) drawn.emplace_back(subject[s], subject[s] * views[s]);
    total += subject[s] * views[s];
  }
  std::sort(drawn.begin(), drawn.end(), [](const auto& a, const auto& b) { return a > b; });
  const size_t tenth = std::max<size_t>(1, drawn.size() / 10);
  double rare = 0.0;
  for (size_t i = 0; i < tenth; ++i) rare += drawn[i].second;
  char line[256];
  std::snprintf(line, sizeof(line),
                "hair colour balance %.2f (bandwidth %.3f): subject weights %.2f-%.2f, the rarest "
                "tenth of %zu subjects drawn %.1f %% of the time (uniform: 10 %%)",
                exponent, bandwidth, drawn.back().first, drawn.front().first, drawn.size(),
                100.0 * rare / total);
  *summary = line;
  return CumulativeWeights(EntryWeights(dataset, subject));
}

}  // namespace gh::model
