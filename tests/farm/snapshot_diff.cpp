// snapshot_diff A.pt B.pt: compares every tensor of two training snapshots (generator, EMA
// generator, discriminator, optimiser states) and the counters bit for bit; text entries (the
// options, which hold the run folder) are not compared. Exit 0 when all are equal,
// 1 when any differs (each difference is listed), 3 when a file cannot be read. The farm test uses
// it: a requeued training must end with the same parameters as an unbroken one.
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

namespace {

// Compares archive `a` with `b` under `prefix`; returns the number of differing entries.
int Compare(torch::serialize::InputArchive& a, torch::serialize::InputArchive& b,
            const std::string& prefix, int* tensors) {
  int differences = 0;
  std::vector<std::string> keys_a = a.keys(), keys_b = b.keys();
  std::sort(keys_a.begin(), keys_a.end());
  std::sort(keys_b.begin(), keys_b.end());
  if (keys_a != keys_b) {
    std::printf("entries differ under '%s' (%zu vs %zu)\n", prefix.c_str(), keys_a.size(),
                keys_b.size());
    ++differences;
  }
  for (const std::string& key : keys_a) {
    const std::string name = prefix.empty() ? key : prefix + "." + key;
    torch::Tensor ta, tb;
    if (a.try_read(key, ta)) {
      if (!b.try_read(key, tb)) {
        std::printf("only in the first: %s\n", name.c_str());
        ++differences;
      } else if (!ta.sizes().equals(tb.sizes()) || ta.dtype() != tb.dtype() ||
                 !torch::equal(ta, tb)) {
        std::printf("differs: %s\n", name.c_str());
        ++differences;
      }
      ++*tensors;
      continue;
    }
    torch::serialize::InputArchive sa, sb;
    if (a.try_read(key, sa)) {
      if (!b.try_read(key, sb)) {
        std::printf("only in the first: %s\n", name.c_str());
        ++differences;
      } else {
        differences += Compare(sa, sb, name, tensors);
      }
      continue;
    }
    c10::IValue va, vb;
    if (a.try_read(key, va)) {
      // Text entries (the options as JSON) name the run's own folder and --resume: not state.
      if (va.isString()) continue;
      if (!b.try_read(key, vb) || !(va == vb)) {
        std::printf("differs: %s\n", name.c_str());
        ++differences;
      }
    }
  }
  return differences;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: snapshot_diff A.pt B.pt\n");
    return 2;
  }
  torch::serialize::InputArchive a, b;
  try {
    a.load_from(argv[1]);
    b.load_from(argv[2]);
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "snapshot_diff: cannot read: %s\n", e.what_without_backtrace());
    return 3;
  }
  int tensors = 0;
  const int differences = Compare(a, b, "", &tensors);
  std::printf("%d tensors compared, %d differences\n", tensors, differences);
  return differences == 0 && tensors > 0 ? 0 : 1;
}
