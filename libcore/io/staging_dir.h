#pragma once
// A stage's output folder changes as one: everything is written into `<out>.partial`, which
// Publish() renames onto `out`. A run killed at any moment leaves the old folder or the new one,
// never a mix, and no half folder under the name a later stage reads.
#include "base/fileio.h"

namespace gh::io {

class StagingDir {
 public:
  // Removes a `<out>.partial` left by a killed run and creates it empty.
  explicit StagingDir(const std::string& out);
  ~StagingDir();  // removes the staging folder unless it was published
  StagingDir(const StagingDir&) = delete;
  StagingDir& operator=(const StagingDir&) = delete;

  const fs::path& path() const { return temp_; }
  // With `replace`, a finished `out` of an earlier run is moved aside and removed after the swap;
  // without it an existing `out` is an error.
  void Publish(bool replace = false);

 private:
  fs::path out_, temp_;
  bool published_ = false;
};

}  // namespace gh::io
