#pragma once
// Joins the shards of one teacher run (make-dataset teacher --shard I/N) into the data set that a
// single run writes, byte for byte: the shards must agree on the teacher, resolution and files,
// and together hold every shard exactly once.
#include <functional>
#include <string>
#include <vector>

#include "base/fileio.h"

namespace gh::io {

struct MergeSummary {
  int shards = 0;
  int subjects = 0;
  long images = 0;
};

// Reads and checks every shard folder of `inputs` (InputError naming the shard's manifest and the
// reason), then writes the merged data set to `out` as one folder (io/staging_dir.h);
// `finish(staging)` adds the caller's files (its run record) before the folder is swapped in, so
// a kill after the swap leaves a complete folder.
MergeSummary MergeShards(const std::vector<std::string>& inputs, const std::string& out,
                         const std::function<void(const fs::path&)>& finish);

}  // namespace gh::io
