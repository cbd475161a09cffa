#include "stages/teacher.h"

#include <algorithm>
#include <cmath>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/npy.h"
#include "base/rng.h"
#include "base/shard.h"
#include "io/dataset.h"
#include "io/runrecord.h"
#include "io/staging_dir.h"
#include "teacher/rigs.h"
#include "teacher/teacher.h"

namespace gh::stages {
namespace {

// The data set manifest's record of the teacher and its pose sampler.
Json TeacherJson(const TeacherOptions& o) {
  return Json{{"name", "procedural"},
              {"version", 1},
              {"subjects", o.subjects},
              {"views", o.views},
              {"seed", o.seed},
              {"antialias", o.antialias},
              {"pose_sampler",
               {{"pitch_mean_deg", o.pitch_mean_deg},
                {"pitch_std_deg", o.pitch_std_deg},
                {"pitch_max_deg", o.pitch_max_deg},
                {"pitch_uniform", o.pitch_uniform},
                {"radius", kOrbitRadius},
                {"focal_norm", kDefaultFocalNorm}}}};
}

void LogCorrelation() {
  const teacher::HairFaceCorrelation c = teacher::MeasureHairFaceCorrelation(0, 10000);
  LogInfo(
      "hair-face correlation over %d seeds: length vs jaw width r = %.3f, vs brow ridge r = %.3f, "
      "vs masculinity factor r = %.3f",
      c.count, c.length_vs_jaw, c.length_vs_brow, c.length_vs_masculinity);
}

}  // namespace

void TeacherOptions::Check() const {
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(subjects >= 1, "subjects", "must be at least 1");
  GH_CHECK_OPTION(views >= 1, "views", "must be at least 1");
  GH_CHECK_OPTION(res >= 16 && res <= 4096, "res", "must be in [16, 4096] pixels");
  GH_CHECK_OPTION(static_cast<uint64_t>(seed) + subjects <= (1ull << 32), "seed",
                  "plus subjects must stay below 2^32");
  int index = 0, count = 1;
  ParseShard(shard, &index, &count);
  GH_CHECK_OPTION(count <= subjects, "shard", "has more shards than subjects");
  GH_CHECK_OPTION(std::isfinite(pitch_std_deg) && pitch_std_deg >= 0.0, "pitch_std_deg",
                  "must be >= 0 degrees");
  GH_CHECK_OPTION(std::isfinite(pitch_max_deg) && pitch_max_deg >= 0.0 && pitch_max_deg < 89.0,
                  "pitch_max_deg", "must be in [0, 89) degrees");
  GH_CHECK_OPTION(std::isfinite(pitch_mean_deg) && std::fabs(pitch_mean_deg) <= pitch_max_deg,
                  "pitch_mean_deg", "must lie within +-pitch_max_deg");
  GH_CHECK_OPTION(preview_subjects >= 1, "preview_subjects", "must be at least 1");
}

void Teacher::Run(const TeacherOptions& o) {
  o.Check();
  LogHeading("make-dataset teacher");
  Timer timer;
  int shard_index = 0, shard_count = 1, first = 0, num = 0;
  ParseShard(o.shard, &shard_index, &shard_count);
  ShardRange(o.subjects, shard_index, shard_count, &first, &num);
  LogInfo("subjects %d..%d of %d (shard %d/%d), %d views each, %dx%d, seeds %u..%u", first,
          first + num - 1, o.subjects, shard_index, shard_count, o.views, o.res, o.res,
          o.seed + first, o.seed + first + num - 1);
  LogCorrelation();
  // Everything goes to <out>.partial, swapped in at the end (a leftover <out>.old of a run
  // killed during the swap goes first).
  std::error_code ec;
  RequireWritableDir(o.out, "out");  // an existing file is refused, not replaced by the data set
  if (!fs::exists(o.out, ec) && fs::exists(o.out + ".old", ec)) fs::rename(o.out + ".old", o.out);
  fs::remove_all(o.out + ".old", ec);
  io::StagingDir staging(o.out);
  const fs::path out = staging.path();
  for (const char* sub : {"images", "masks", "segs"}) fs::create_directories(out / sub);
  PoseSamplerOptions sampler;
  sampler.pitch_mean_deg = o.pitch_mean_deg;
  sampler.pitch_std_deg = o.pitch_std_deg;
  sampler.pitch_max_deg = o.pitch_max_deg;
  sampler.pitch_uniform = o.pitch_uniform;
  teacher::TeacherRenderSettings settings;
  settings.antialias = o.antialias;

  std::vector<io::DatasetEntry> entries;
  std::vector<float> latents;
  Json subjects = Json::array();
  std::vector<Image> preview_cells;
  const int preview_res = std::min(o.res, 192);
  const double preview_yaws[5] = {0.0, 45.0, 90.0, 135.0, 180.0};
  Progress progress("teacher images", static_cast<long>(num) * o.views);
  for (int s = 0; s < num; ++s) {
    const int subject = first + s;
    const uint32_t seed = o.seed + static_cast<uint32_t>(subject);
    const std::vector<double> z = LatentFromSeed(seed);
    for (double v : z) latents.push_back(static_cast<float>(v));
    const teacher::ProceduralTeacher teacher(z);
    subjects.push_back({{"seed", seed}, {"style", teacher.style()}});
    std::mt19937_64 rng = teacher::SubjectPoseRng(seed);
    for (int v = 0; v < o.views; ++v) {
      const Pose pose = SamplePose(sampler, rng);
      const Camera cam = OrbitCamera(pose.yaw_deg, pose.pitch_deg, sampler.radius,
                                     Eigen::Vector3d::Zero(), sampler.focal_norm);
      const teacher::TeacherRender r = teacher.Render(cam, o.res, o.res, settings);
      io::DatasetEntry e;
      e.image = io::DatasetImageName(static_cast<long>(subject) * o.views + v);
      e.label = ToLabel(cam);
      e.latent_row = s;
      e.seed = seed;
      e.yaw_deg = pose.yaw_deg;
      e.pitch_deg = pose.pitch_deg;
      const std::string file = fs::path(e.image).filename().string();
      WriteImage((out / e.image).string(), r.rgb);
      WriteLabelImage((out / "masks" / file).string(), r.mask);
      WriteLabelImage((out / "segs" / file).string(), r.seg);
      entries.push_back(e);
      progress.Step();
    }
    if (o.preview && s < o.preview_subjects) {
      std::vector<Image> segs;
      for (double yaw : preview_yaws) {
        const teacher::TeacherRender r =
            teacher.Render(OrbitCamera(yaw, 0.0), preview_res, preview_res, settings);
        preview_cells.push_back(r.rgb);
        segs.push_back(ColorizeSegmentation(r.seg));
      }
      preview_cells.insert(preview_cells.end(), segs.begin(), segs.end());
    }
  }
  progress.Finish();
  WriteNpy((out / "latents.npy").string(), MakeNpy(latents, {num, kLatentDim}));
  WriteJsonAtomic(out / "dataset.json", io::Eg3dLabelsJson(entries));
  if (o.preview && !preview_cells.empty()) {
    WriteImage((out / "preview.png").string(), MakeGrid(preview_cells, 10));
  }
  io::WriteRunRecord(out, "make-dataset-teacher", Json(o));
  // The manifest last: its presence marks a complete dataset.
  WriteJsonAtomic(
      out / "manifest.json",
      io::MakeDatasetManifest(o.res, TeacherJson(o),
                              io::DatasetShardJson(shard_index, shard_count, first, num), entries,
                              num, subjects, true, true));
  staging.Publish(/*replace=*/true);
  const double seconds = timer.Seconds();
  LogInfo("wrote %zu images to %s in %s (%.2f images/s)", entries.size(), o.out.c_str(),
          FormatDuration(seconds).c_str(), entries.size() / std::max(seconds, 1e-9));
}

}  // namespace gh::stages
