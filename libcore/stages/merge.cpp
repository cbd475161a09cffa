#include "stages/merge.h"

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "io/merge.h"
#include "io/runrecord.h"

namespace gh::stages {

void MergeOptions::Check() const {
  GH_CHECK_OPTION(!inputs.empty(), "inputs", "must name at least one shard folder");
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(!fs::exists(out), "out", "already exists: " + out);
}

void Merge::Run(const MergeOptions& o) {
  o.Check();
  LogHeading("make-dataset merge");
  Timer timer;
  RequireWritableDir(fs::path(o.out).parent_path(), "out");
  const io::MergeSummary merged = io::MergeShards(o.inputs, o.out, [&](const fs::path& staging) {
    io::WriteRunRecord(staging, "make-dataset-merge", Json(o));
  });
  LogInfo("merged %d shards (%d subjects, %ld images) into %s in %s", merged.shards,
          merged.subjects, merged.images, o.out.c_str(), FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
