#pragma once
// Shards of a stage's subjects ("I/N": shard I of N, contiguous subject ranges), so a farm runs
// one array task per shard and every shard agrees on who is where.
#include <string>

namespace gh {

// "I/N" -> (I, N); "" -> (0, 1). Throws OptionError naming `field`.
void ParseShard(const std::string& text, int* index, int* count,
                const std::string& field = "shard");
// Subjects [first, first + num) of shard `index` of `count` over `subjects`.
void ShardRange(int subjects, int index, int count, int* first, int* num);

}  // namespace gh
