#pragma once
// Training batches from a teacher dataset, decoded on background threads. The batch of step s is a
// pure function of (seed, s), so a resumed run sees exactly the batches of an unbroken one.
#include <torch/torch.h>

#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "io/dataset.h"

namespace gh::model {

struct TrainBatch {
  long step = 0;
  std::vector<int> entries;     // dataset entry indices
  torch::Tensor z;              // [B,512] latents of the teacher subjects
  torch::Tensor labels;         // [B,25] camera labels
  torch::Tensor rolled_labels;  // [B,25] labels of the previous sample of the global batch (GPC)
  torch::Tensor rgb;            // [B,3,R,R] in [0,1] on white
  torch::Tensor mask;           // [B,1,R,R] in [0,1]
  torch::Tensor seg;            // [B,R,R] int64 labels 0 / 1 face / 2 hair
};

// Decodes entry `index` at `resolution` (the dataset resolution divided by an integer factor:
// box filter for RGB and mask, the centre sample for labels). Throws InputError naming the file.
void LoadEntry(const io::Dataset& dataset, int index, int resolution, torch::Tensor* rgb,
               torch::Tensor* mask, torch::Tensor* seg);

// The latent z [512] and the camera label [25] of entry `index` (copies): the pair train gives
// the generator for the entry's image.
torch::Tensor EntryLatent(const io::Dataset& dataset, int index);
torch::Tensor EntryLabel(const io::Dataset& dataset, int index);

// The dataset entries of step `step`, drawn with replacement: uniformly, or in proportion to the
// weights whose cumulative sums are given (model/sampling.h; one per entry).
std::vector<int> BatchEntries(uint64_t seed, long step, int batch, int num_entries);
std::vector<int> BatchEntries(uint64_t seed, long step, int batch,
                              const std::vector<double>& cumulative_weights);

class BatchLoader {
 public:
  // Batches for steps first_step, first_step + 1, ... decoded by `threads` workers, at most
  // `prefetch` ahead. Decoded entries are kept in memory up to `cache_bytes` (17 bytes a pixel:
  // RGB and mask as floats, labels as bytes); entries beyond it are decoded again each time they
  // are drawn, so a data set of any size trains in bounded memory.
  // `batch` is the global batch; this loader yields its samples slice_begin .. + slice_count
  // (a data-parallel process's share; slice_count 0 = the whole batch). Entries are drawn
  // uniformly, or by `cumulative_weights` where it is not empty, for the steps before
  // `weighted_until_step` (< 0: all of them) and uniformly from it on.
  BatchLoader(const io::Dataset& dataset, int resolution, int batch, uint64_t seed, long first_step,
              int threads, int prefetch, int slice_begin, int slice_count, size_t cache_bytes,
              std::vector<double> cumulative_weights = {}, long weighted_until_step = -1);
  ~BatchLoader();
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;
  TrainBatch Next();     // rethrows a worker's error
  size_t CachedBytes();  // memory held by cached entries (at most cache_bytes)
  int CachedEntries();

 private:
  void Work();
  TrainBatch Assemble(long step);
  const io::Dataset& dataset_;
  int resolution_, batch_, prefetch_, slice_begin_, slice_count_;
  uint64_t seed_;
  std::vector<double> cumulative_weights_;
  long weighted_until_step_;
  std::mutex mutex_;
  std::condition_variable cv_;
  long next_to_make_, next_to_take_;
  std::map<long, TrainBatch> ready_;
  std::vector<torch::Tensor> cache_rgb_, cache_mask_, cache_seg_;
  std::vector<char> cached_;
  size_t cache_limit_ = 0, cache_used_ = 0;
  int cache_count_ = 0;
  std::exception_ptr error_;
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace gh::model
