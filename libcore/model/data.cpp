#include "model/data.h"

#include <algorithm>
#include <random>

#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"

namespace gh::model {

namespace F = torch::nn::functional;

namespace {

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

std::vector<int> BatchEntries(uint64_t seed, long step, int batch, int num_entries) {
  std::mt19937_64 rng(SplitMix(seed * 0x100000001B3ull + static_cast<uint64_t>(step)));
  std::uniform_int_distribution<int> pick(0, num_entries - 1);
  std::vector<int> entries(batch);
  for (int& e : entries) e = pick(rng);
  return entries;
}

std::vector<int> BatchEntries(uint64_t seed, long step, int batch,
                              const std::vector<double>& cumulative_weights) {
  if (cumulative_weights.empty() || !(cumulative_weights.back() > 0.0)) {
    throw Error("BatchEntries: no positive weights");
  }
  std::mt19937_64 rng(SplitMix(seed * 0x100000001B3ull + static_cast<uint64_t>(step)));
  std::uniform_real_distribution<double> pick(0.0, cumulative_weights.back());
  std::vector<int> entries(batch);
  for (int& e : entries) {
    const auto it =
        std::upper_bound(cumulative_weights.begin(), cumulative_weights.end(), pick(rng));
    e = static_cast<int>(std::min<ptrdiff_t>(
        it - cumulative_weights.begin(), static_cast<ptrdiff_t>(cumulative_weights.size()) - 1));
  }
  return entries;
}

torch::Tensor EntryLatent(const io::Dataset& dataset, int index) {
  const io::DatasetEntry& entry = dataset.entries.at(index);
  const float* row = dataset.latents.data() + static_cast<size_t>(entry.latent_row) * 512;
  return torch::from_blob(const_cast<float*>(row), {512}, torch::kFloat).clone();
}

torch::Tensor EntryLabel(const io::Dataset& dataset, int index) {
  const io::DatasetEntry& entry = dataset.entries.at(index);
  return torch::from_blob(const_cast<float*>(entry.label.data()), {25}, torch::kFloat).clone();
}

void LoadEntry(const io::Dataset& dataset, int index, int resolution, torch::Tensor* rgb,
               torch::Tensor* mask, torch::Tensor* seg) {
  const io::DatasetEntry& entry = dataset.entries.at(index);
  const std::string image_path = dataset.ImagePath(entry);
  const std::string mask_path = dataset.MaskPath(entry);
  const std::string seg_path = dataset.SegPath(entry);
  const Image image = ReadImage(image_path);
  const LabelImage mask_image = ReadLabelImage(mask_path);
  const LabelImage seg_image = ReadLabelImage(seg_path);
  const int size = image.width;
  if (image.height != size || image.channels < 3) {
    throw InputError(image_path, "expected a square RGB image, got " + std::to_string(image.width) +
                                     "x" + std::to_string(image.height) + "x" +
                                     std::to_string(image.channels));
  }
  if (mask_image.width != size || mask_image.height != size) {
    throw InputError(mask_path, "mask size differs from its image (" + std::to_string(size) + ")");
  }
  if (seg_image.width != size || seg_image.height != size) {
    throw InputError(seg_path, "segmentation size differs from its image");
  }
  if (size < resolution || size % resolution != 0) {
    throw InputError(image_path, "image size " + std::to_string(size) +
                                     " is not a multiple of the training resolution " +
                                     std::to_string(resolution));
  }
  auto full = torch::from_blob(const_cast<float*>(image.data.data()), {size, size, image.channels},
                               torch::kFloat)
                  .index({"...", torch::indexing::Slice(0, 3)})
                  .permute({2, 0, 1})
                  .clone();
  if (!torch::isfinite(full).all().item<bool>()) throw InputError(image_path, "non-finite pixels");
  auto m =
      torch::from_blob(const_cast<uint8_t*>(mask_image.data.data()), {1, size, size}, torch::kUInt8)
          .to(torch::kFloat) /
      255.0;
  auto s =
      torch::from_blob(const_cast<uint8_t*>(seg_image.data.data()), {size, size}, torch::kUInt8)
          .to(torch::kLong);
  if (s.max().item<int64_t>() > 2) {
    throw InputError(seg_path, "labels must be 0 (background), 1 (face) or 2 (hair)");
  }
  const int factor = size / resolution;
  if (factor > 1) {
    full = F::avg_pool2d(full.unsqueeze(0), F::AvgPool2dFuncOptions(factor)).squeeze(0);
    m = F::avg_pool2d(m.unsqueeze(0), F::AvgPool2dFuncOptions(factor)).squeeze(0);
    using torch::indexing::Slice;
    s = s.index({Slice(factor / 2, torch::indexing::None, factor),
                 Slice(factor / 2, torch::indexing::None, factor)})
            .clone();
  }
  *rgb = full;
  *mask = m.clone();
  *seg = s.clone();
}

BatchLoader::BatchLoader(const io::Dataset& dataset, int resolution, int batch, uint64_t seed,
                         long first_step, int threads, int prefetch, int slice_begin,
                         int slice_count, size_t cache_bytes,
                         std::vector<double> cumulative_weights, long weighted_until_step)
    : dataset_(dataset),
      resolution_(resolution),
      batch_(batch),
      prefetch_(std::max(1, prefetch)),
      slice_begin_(slice_begin),
      slice_count_(slice_count > 0 ? slice_count : batch - slice_begin),
      seed_(seed),
      cumulative_weights_(std::move(cumulative_weights)),
      weighted_until_step_(weighted_until_step),
      next_to_make_(first_step),
      next_to_take_(first_step),
      cache_limit_(cache_bytes) {
  const size_t n = dataset.entries.size();
  if (!cumulative_weights_.empty() && cumulative_weights_.size() != n) {
    throw Error("BatchLoader: " + std::to_string(cumulative_weights_.size()) + " weights for " +
                std::to_string(n) + " entries");
  }
  cache_rgb_.resize(n);
  cache_mask_.resize(n);
  cache_seg_.resize(n);
  cached_.assign(n, 0);
  for (int t = 0; t < std::max(1, threads); ++t) workers_.emplace_back([this] { Work(); });
}

BatchLoader::~BatchLoader() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& w : workers_) w.join();
}

TrainBatch BatchLoader::Assemble(long step) {
  TrainBatch b;
  b.step = step;
  const bool weighted =
      !cumulative_weights_.empty() && (weighted_until_step_ < 0 || step < weighted_until_step_);
  const auto all =
      weighted ? BatchEntries(seed_, step, batch_, cumulative_weights_)
               : BatchEntries(seed_, step, batch_, static_cast<int>(dataset_.entries.size()));
  b.entries.assign(all.begin() + slice_begin_, all.begin() + slice_begin_ + slice_count_);
  std::vector<torch::Tensor> rgb, mask, seg, z, labels;
  for (int e : b.entries) {
    bool have;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      have = cached_[e] != 0;
    }
    if (have) {
      rgb.push_back(cache_rgb_[e]);
      mask.push_back(cache_mask_[e]);
      seg.push_back(cache_seg_[e].to(torch::kLong));
    } else {
      torch::Tensor r, m, s;
      LoadEntry(dataset_, e, resolution_, &r, &m, &s);
      rgb.push_back(r);
      mask.push_back(m);
      seg.push_back(s);
      // Labels are 0..2: a byte each in the cache, int64 only in the batch.
      const size_t bytes = r.nbytes() + m.nbytes() + static_cast<size_t>(s.numel());
      std::lock_guard<std::mutex> lock(mutex_);
      if (cached_[e] == 0 && cache_used_ + bytes <= cache_limit_) {
        cache_rgb_[e] = r;
        cache_mask_[e] = m;
        cache_seg_[e] = s.to(torch::kUInt8);
        cached_[e] = 1;
        cache_used_ += bytes;
        ++cache_count_;
      }
    }
    z.push_back(EntryLatent(dataset_, e));
    labels.push_back(EntryLabel(dataset_, e));
  }
  std::vector<torch::Tensor> rolled;
  for (int i = 0; i < slice_count_; ++i) {
    const int previous = all[(slice_begin_ + i + batch_ - 1) % batch_];
    rolled.push_back(torch::from_blob(const_cast<float*>(dataset_.entries[previous].label.data()),
                                      {25}, torch::kFloat)
                         .clone());
  }
  b.rolled_labels = torch::stack(rolled);
  b.rgb = torch::stack(rgb);
  b.mask = torch::stack(mask);
  b.seg = torch::stack(seg);
  b.z = torch::stack(z);
  b.labels = torch::stack(labels);
  return b;
}

void BatchLoader::Work() {
  for (;;) {
    long step;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || next_to_make_ < next_to_take_ + prefetch_; });
      if (stop_) return;
      step = next_to_make_++;
    }
    try {
      TrainBatch b = Assemble(step);
      std::lock_guard<std::mutex> lock(mutex_);
      ready_[step] = std::move(b);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    cv_.notify_all();
  }
}

size_t BatchLoader::CachedBytes() {
  std::lock_guard<std::mutex> lock(mutex_);
  return cache_used_;
}

int BatchLoader::CachedEntries() {
  std::lock_guard<std::mutex> lock(mutex_);
  return cache_count_;
}

TrainBatch BatchLoader::Next() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [&] { return error_ || ready_.count(next_to_take_) > 0; });
  if (error_) std::rethrow_exception(error_);
  TrainBatch b = std::move(ready_[next_to_take_]);
  ready_.erase(next_to_take_);
  ++next_to_take_;
  lock.unlock();
  cv_.notify_all();
  return b;
}

}  // namespace gh::model
