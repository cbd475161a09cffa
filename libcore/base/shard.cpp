#include "base/shard.h"

#include <cstdint>
#include <cstdio>

#include "base/error.h"

namespace gh {

void ParseShard(const std::string& text, int* index, int* count, const std::string& field) {
  *index = 0;
  *count = 1;
  if (text.empty()) return;
  int i = -1, n = -1;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%d/%d%c", &i, &n, &tail) != 2 || n < 1 || i < 0 || i >= n) {
    throw OptionError(field, "must be I/N with 0 <= I < N, got '" + text + "'");
  }
  *index = i;
  *count = n;
}

void ShardRange(int subjects, int index, int count, int* first, int* num) {
  const int64_t a = static_cast<int64_t>(subjects) * index / count;
  const int64_t b = static_cast<int64_t>(subjects) * (index + 1) / count;
  *first = static_cast<int>(a);
  *num = static_cast<int>(b - a);
}

}  // namespace gh
