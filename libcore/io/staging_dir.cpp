#include "io/staging_dir.h"

#include "base/error.h"

namespace gh::io {

StagingDir::StagingDir(const std::string& out) : out_(out), temp_(out + ".partial") {
  fs::remove_all(temp_);
  fs::create_directories(temp_);
}

StagingDir::~StagingDir() {
  if (!published_) {
    std::error_code ec;
    fs::remove_all(temp_, ec);
  }
}

void StagingDir::Publish(bool replace) {
  std::error_code ec;
  const fs::path old = out_.string() + ".old";
  if (fs::exists(out_)) {
    if (!replace)
      throw Error("cannot publish " + temp_.string() + ": " + out_.string() + " exists");
    fs::remove_all(old, ec);
    fs::rename(out_, old);
  }
  if (out_.has_parent_path()) fs::create_directories(out_.parent_path());
  fs::rename(temp_, out_);
  published_ = true;
  fs::remove_all(old, ec);
}

}  // namespace gh::io
