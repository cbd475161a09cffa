#include "stages/capture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/rng.h"
#include "base/shard.h"
#include "io/capture.h"
#include "io/runrecord.h"
#include "teacher/rigs.h"
#include "teacher/teacher.h"

namespace gh::stages {

void CaptureOptions::Check() const {
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(subjects >= 1, "subjects", "must be at least 1");
  GH_CHECK_OPTION(cameras >= 16 && cameras <= 512, "cameras",
                  "must be in [16, 512] (a capture dome)");
  GH_CHECK_OPTION(res >= 16 && res <= 4096, "res", "must be in [16, 4096] pixels");
  GH_CHECK_OPTION(std::isfinite(distance) && distance > 1.0 && distance < 20.0, "distance",
                  "must be in (1, 20) world units (outside the head)");
  GH_CHECK_OPTION(head_mesh_res >= 16 && head_mesh_res <= 256, "head_mesh_res",
                  "must be in [16, 256]");
  int index = 0, count = 1;
  ParseShard(shard, &index, &count);
  GH_CHECK_OPTION(count <= subjects, "shard", "has more shards than subjects");
}

void Capture::Run(const CaptureOptions& o) {
  o.Check();
  LogHeading("make-dataset capture");
  Timer timer;
  RequireWritableDir(o.out, "out");  // an impossible --out is exit 2, before the work
  fs::create_directories(o.out);
  io::Capture capture;
  capture.width = capture.height = o.res;
  capture.cameras = teacher::CaptureDome(o.cameras, o.distance);
  for (size_t c = 0; c < capture.cameras.size(); ++c) {
    char name[32];
    std::snprintf(name, sizeof(name), "cam%03zu", c);
    capture.camera_names.push_back(name);
  }
  int shard_index = 0, shard_count = 1, first = 0, num = 0;
  ParseShard(o.shard, &shard_index, &shard_count);
  ShardRange(o.subjects, shard_index, shard_count, &first, &num);
  LogInfo("subjects %d..%d of %d (shard %d/%d), %d cameras at %.2f world units, %dx%d", first,
          first + num - 1, o.subjects, shard_index, shard_count, o.cameras, o.distance, o.res,
          o.res);
  Progress progress("capture views", static_cast<long>(num) * o.cameras);
  RemoveStaleTemps(o.out);  // a killed run's temporaries (set manifest, preview, run record)
  std::vector<Image> preview_cells;
  const int preview_rows = std::min(o.subjects, 4);
  const int preview_res = std::min(o.res, 160);
  // Folder names are global subject indices, so every shard lists the same set.
  std::vector<std::string> folders;
  for (int i = 0; i < o.subjects; ++i) {
    char folder[32];
    std::snprintf(folder, sizeof(folder), "subject_%03d", i);
    folders.push_back(folder);
  }
  teacher::TeacherRenderSettings settings;
  settings.antialias = o.antialias;
  settings.shade = false;
  for (int i = first; i < first + num; ++i) {
    const uint32_t seed = o.seed + static_cast<uint32_t>(i);
    const teacher::ProceduralTeacher teacher(LatentFromSeed(seed));
    const std::string dir = (fs::path(o.out) / folders[i]).string();
    const bool previewed = o.preview && i < preview_rows;
    if (!previewed && io::CaptureComplete(dir, seed, o.res, capture.cameras.size())) {
      LogInfo("skipping %s: already captured", folders[i].c_str());
      progress.Step(o.cameras);
      continue;
    }
    fs::create_directories(fs::path(dir) / "seg");
    for (const fs::path& d : {fs::path(dir), fs::path(dir) / "seg"}) RemoveStaleTemps(d);
    capture.segs.clear();
    for (const Camera& camera : capture.cameras) {
      capture.segs.push_back(teacher.Render(camera, o.res, o.res, settings).seg);
      progress.Step();
    }
    capture.head = teacher.HeadMesh(o.head_mesh_res);
    capture.has_head = true;
    io::WriteCapture(dir, capture, seed, Json{{"style", teacher.style()}});
    if (previewed) {
      const int picks = 6;
      for (int k = 0; k < picks; ++k) {
        const size_t c = static_cast<size_t>(k) * capture.cameras.size() / picks;
        preview_cells.push_back(teacher.Render(capture.cameras[c], preview_res, preview_res).rgb);
      }
      const teacher::TeacherRender seg =
          teacher.Render(capture.cameras[0], preview_res, preview_res, settings);
      preview_cells.push_back(ColorizeSegmentation(seg.seg));
    }
  }
  progress.Finish();
  io::WriteCaptureSetManifest(o.out, folders, o.cameras, o.res, o.res);
  if (o.preview && !preview_cells.empty()) {
    WriteImage((fs::path(o.out) / "preview.png").string(), MakeGrid(preview_cells, 7));
  }
  io::WriteRunRecord(o.out, "make-dataset-capture", Json(o));
  LogInfo("wrote %d subjects to %s in %s", num, o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
