#pragma once
// `make-dataset merge`: joins the shards of one teacher run into the data set a single run
// writes (io/merge.h).
#include <string>
#include <vector>

#include "base/options.h"

namespace gh::stages {

#define GH_MERGE_OPTIONS(X)                                                \
  X(std::vector<std::string>, inputs, {}, "", "shard folders (any order)") \
  X(std::string, out, "", "", "output folder (must not exist)")

GH_OPTIONS_STRUCT(MergeOptions, GH_MERGE_OPTIONS);

struct Merge {
  GH_STAGE(MergeOptions, "merge", "join teacher shards into one dataset");
  static void Run(const Options& options);
};

}  // namespace gh::stages
