#include "teacher/stages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/mesh.h"
#include "base/npy.h"
#include "base/rng.h"
#include "base/runrecord.h"
#include "teacher/dataset.h"
#include "teacher/teacher.h"

namespace gh {

// ---------------------------------------------------------------- options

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

void TeacherDatasetOptions::Check() const {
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

void MergeOptions::Check() const {
  GH_CHECK_OPTION(!inputs.empty(), "inputs", "must name at least one shard folder");
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(!fs::exists(out), "out", "already exists: " + out);
}

void ImportOptions::Check() const {
  GH_CHECK_OPTION(!images.empty(), "images", "must name the folder of the images");
  GH_CHECK_OPTION(!labels.empty(), "labels", "must name the EG3D dataset.json");
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(!fs::exists(out), "out", "already exists: " + out);
  GH_CHECK_OPTION(latents.empty() != seeds.empty(), latents.empty() ? "seeds" : "latents",
                  "give exactly one of --latents FILE and --seeds LIST");
  GH_CHECK_OPTION(!masks.empty() || !segs.empty(), "masks",
                  "or --segs is needed (renders may have a background; the mask tells the head)");
  if (!seeds.empty()) ParseSeedList(seeds, "seeds");
}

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

// ---------------------------------------------------------------- helpers

namespace {

// Writes into `<out>.partial` and renames it onto `out` at the end: no partial dataset under `out`.
class StagingDir {
 public:
  explicit StagingDir(const std::string& out) : out_(out), temp_(out + ".partial") {
    fs::remove_all(temp_);
    fs::create_directories(temp_);
  }
  ~StagingDir() {
    if (!published_) {
      std::error_code ec;
      fs::remove_all(temp_, ec);
    }
  }
  const fs::path& path() const { return temp_; }
  // With `replace`, a finished `out` of an earlier run is moved aside and removed after the
  // swap: a run killed at any moment leaves the old dataset or the new one, never a mix.
  void Publish(bool replace = false) {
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

 private:
  fs::path out_, temp_;
  bool published_ = false;
};

Json TeacherJson(const TeacherDatasetOptions& o) {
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

Json ShardJson(int index, int count, int first, int num) {
  return Json{{"index", index}, {"count", count}, {"first_subject", first}, {"num_subjects", num}};
}

// Camera poses of a subject: their own stream, seeded by the subject's seed (shards agree).
std::mt19937_64 PoseRng(uint32_t seed) { return std::mt19937_64(0x9E3779B97F4A7C15ull ^ seed); }

void LogCorrelation() {
  const HairFaceCorrelation c = MeasureHairFaceCorrelation(0, 10000);
  LogInfo(
      "hair-face correlation over %d seeds: length vs jaw width r = %.3f, vs brow ridge r = %.3f, "
      "vs masculinity factor r = %.3f",
      c.count, c.length_vs_jaw, c.length_vs_brow, c.length_vs_masculinity);
}

Image MaskToImage(const LabelImage& mask) { return LabelToImage(mask, 255.0f); }

}  // namespace

// ---------------------------------------------------------------- capture

std::vector<Camera> CaptureDome(int count, double distance) {
  // Rings at three heights around the head (above, level, below) and a few cameras on top.
  const int top = std::max(2, count / 8);
  const int rest = count - top;
  const double ring_pitch[3] = {-40.0, -10.0, 20.0};  // degrees; negative looks from above
  std::vector<Camera> cams;
  for (int r = 0; r < 3; ++r) {
    const int n = rest / 3 + (r < rest % 3 ? 1 : 0);
    for (int j = 0; j < n; ++j) {
      const double yaw = -180.0 + 360.0 * (j + 0.5 * (r % 2)) / n;
      cams.push_back(OrbitCamera(yaw, ring_pitch[r], distance));
    }
  }
  for (int j = 0; j < top; ++j)
    cams.push_back(OrbitCamera(-180.0 + 360.0 * j / top, -70.0, distance));
  return cams;
}

void RunCapture(const CaptureOptions& o) {
  o.Check();
  LogHeading("make-dataset capture");
  Timer timer;
  RequireWritableDir(o.out, "out");  // an impossible --out is exit 2, before the work
  fs::create_directories(o.out);
  const std::vector<Camera> cams = CaptureDome(o.cameras, o.distance);
  std::vector<std::string> names;
  for (size_t c = 0; c < cams.size(); ++c) {
    char name[32];
    std::snprintf(name, sizeof(name), "cam%03zu", c);
    names.push_back(name);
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
  Json subjects = Json::array();
  for (int i = 0; i < o.subjects; ++i) {
    char folder[32];
    std::snprintf(folder, sizeof(folder), "subject_%03d", i);
    subjects.push_back(folder);
  }
  for (int i = first; i < first + num; ++i) {
    const uint32_t seed = o.seed + static_cast<uint32_t>(i);
    const ProceduralTeacher teacher(LatentFromSeed(seed));
    char folder[32];
    std::snprintf(folder, sizeof(folder), "subject_%03d", i);
    const fs::path dir = fs::path(o.out) / folder;
    // Resumable: a subject whose manifest matches these settings was captured completely (the
    // manifest is written last).
    if (fs::exists(dir / "manifest.json")) {
      try {
        const Json done = ReadManifest(dir / "manifest.json", "3dgh.capture", 1, 1);
        if (done.value("seed", 0u) == seed && done.value("width", 0) == o.res &&
            done.value("cameras", Json::array()).size() == cams.size() &&
            !(o.preview && i < preview_rows)) {
          LogInfo("skipping %s: already captured", folder);
          progress.Step(o.cameras);
          continue;
        }
      } catch (const InputError&) {
        // A damaged manifest: capture the subject again.
      }
    }
    fs::create_directories(dir / "seg");
    for (const fs::path& d : {dir, dir / "seg"}) RemoveStaleTemps(d);  // a killed run's temporaries
    TeacherRenderSettings settings;
    settings.antialias = o.antialias;
    settings.shade = false;
    std::vector<KrtCamera> krt;
    for (size_t c = 0; c < cams.size(); ++c) {
      const TeacherRender r = teacher.Render(cams[c], o.res, o.res, settings);
      WriteLabelImage((dir / "seg" / (names[c] + ".png")).string(), r.seg);
      krt.push_back(KrtFromCamera(cams[c], o.res, o.res, names[c]));
      progress.Step();
    }
    WriteKrt((dir / "cameras.krt").string(), krt);
    WriteMesh((dir / "head.obj").string(), teacher.HeadMesh(o.head_mesh_res));
    Json m = MakeManifest("3dgh.capture", 1);
    m["seed"] = seed;
    m["width"] = o.res;
    m["height"] = o.res;
    m["cameras"] = names;
    m["units"] = "world (EG3D frame; 1 mm = 0.0026827)";
    m["head_mesh"] = "head.obj";
    m["style"] = teacher.style();
    WriteJsonAtomic(dir / "manifest.json", m);
    if (o.preview && i < preview_rows) {
      const int picks = 6;
      for (int k = 0; k < picks; ++k) {
        const size_t c = static_cast<size_t>(k) * cams.size() / picks;
        preview_cells.push_back(teacher.Render(cams[c], preview_res, preview_res).rgb);
      }
      const TeacherRender seg = teacher.Render(cams[0], preview_res, preview_res, settings);
      preview_cells.push_back(ColorizeSegmentation(seg.seg));
    }
  }
  progress.Finish();
  Json set = MakeManifest("3dgh.capture_set", 1);
  set["subjects"] = subjects;
  set["cameras"] = o.cameras;
  set["width"] = o.res;
  set["height"] = o.res;
  WriteJsonAtomic(fs::path(o.out) / "manifest.json", set);
  if (o.preview && !preview_cells.empty()) {
    WriteImage((fs::path(o.out) / "preview.png").string(), MakeGrid(preview_cells, 7));
  }
  WriteRunRecord(o.out, "make-dataset-capture", Json(o));
  LogInfo("wrote %d subjects to %s in %s", num, o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

// ---------------------------------------------------------------- teacher

void RunTeacherDataset(const TeacherDatasetOptions& o) {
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
  StagingDir staging(o.out);
  const fs::path out = staging.path();
  for (const char* sub : {"images", "masks", "segs"}) fs::create_directories(out / sub);
  PoseSamplerOptions sampler;
  sampler.pitch_mean_deg = o.pitch_mean_deg;
  sampler.pitch_std_deg = o.pitch_std_deg;
  sampler.pitch_max_deg = o.pitch_max_deg;
  sampler.pitch_uniform = o.pitch_uniform;
  TeacherRenderSettings settings;
  settings.antialias = o.antialias;

  std::vector<DatasetEntry> entries;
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
    const ProceduralTeacher teacher(z);
    subjects.push_back({{"seed", seed}, {"style", teacher.style()}});
    std::mt19937_64 rng = PoseRng(seed);
    for (int v = 0; v < o.views; ++v) {
      const Pose pose = SamplePose(sampler, rng);
      const Camera cam = OrbitCamera(pose.yaw_deg, pose.pitch_deg, sampler.radius,
                                     Eigen::Vector3d::Zero(), sampler.focal_norm);
      const TeacherRender r = teacher.Render(cam, o.res, o.res, settings);
      DatasetEntry e;
      e.image = DatasetImageName(static_cast<long>(subject) * o.views + v);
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
        const TeacherRender r =
            teacher.Render(OrbitCamera(yaw, 0.0), preview_res, preview_res, settings);
        preview_cells.push_back(r.rgb);
        segs.push_back(ColorizeSegmentation(r.seg));
      }
      preview_cells.insert(preview_cells.end(), segs.begin(), segs.end());
    }
  }
  progress.Finish();
  WriteNpy((out / "latents.npy").string(), MakeNpy(latents, {num, kLatentDim}));
  WriteJsonAtomic(out / "dataset.json", Eg3dLabelsJson(entries));
  if (o.preview && !preview_cells.empty()) {
    WriteImage((out / "preview.png").string(), MakeGrid(preview_cells, 10));
  }
  WriteRunRecord(out, "make-dataset-teacher", Json(o));
  // The manifest last: its presence marks a complete dataset.
  WriteJsonAtomic(
      out / "manifest.json",
      MakeDatasetManifest(o.res, TeacherJson(o), ShardJson(shard_index, shard_count, first, num),
                          entries, num, subjects, true, true));
  staging.Publish(/*replace=*/true);
  const double seconds = timer.Seconds();
  LogInfo("wrote %zu images to %s in %s (%.2f images/s)", entries.size(), o.out.c_str(),
          FormatDuration(seconds).c_str(), entries.size() / std::max(seconds, 1e-9));
}

// ---------------------------------------------------------------- merge

void RunMerge(const MergeOptions& o) {
  o.Check();
  LogHeading("make-dataset merge");
  Timer timer;
  RequireWritableDir(fs::path(o.out).parent_path(), "out");
  struct Shard {
    Dataset data;
    int index = 0, count = 0, first = 0, num = 0;
  };
  std::vector<Shard> shards;
  for (const std::string& dir : o.inputs) {
    Shard s;
    s.data = ReadDataset(dir);
    const fs::path mp = fs::path(dir) / "manifest.json";
    const Json shard = JsonGet<Json>(s.data.manifest, "shard", mp);
    s.index = JsonGet<int>(shard, "index", mp);
    s.count = JsonGet<int>(shard, "count", mp);
    s.first = JsonGet<int>(shard, "first_subject", mp);
    s.num = JsonGet<int>(shard, "num_subjects", mp);
    shards.push_back(std::move(s));
  }
  const Shard& ref = shards.front();
  const std::string ref_path = (fs::path(o.inputs.front()) / "manifest.json").string();
  const Json& ref_teacher = ref.data.manifest["teacher"];
  std::set<int> seen;
  for (size_t i = 0; i < shards.size(); ++i) {
    const Shard& s = shards[i];
    const std::string path = (fs::path(o.inputs[i]) / "manifest.json").string();
    if (s.data.manifest["teacher"] != ref_teacher) {
      throw InputError(path, "teacher parameters differ from " + ref_path);
    }
    if (s.data.resolution != ref.data.resolution) {
      throw InputError(path, "resolution " + std::to_string(s.data.resolution) + " differs from " +
                                 std::to_string(ref.data.resolution) + " in " + ref_path);
    }
    if (s.data.has_masks != ref.data.has_masks || s.data.has_segs != ref.data.has_segs) {
      throw InputError(path, "masks/segmentations present in one shard but not in " + ref_path);
    }
    if (s.count != ref.count) {
      throw InputError(path, "is shard " + std::to_string(s.index) + " of " +
                                 std::to_string(s.count) + " but " + ref_path + " is of " +
                                 std::to_string(ref.count));
    }
    if (!seen.insert(s.index).second) {
      throw InputError(path, "shard " + std::to_string(s.index) + " is given twice");
    }
  }
  if (static_cast<int>(seen.size()) != ref.count) {
    std::string missing;
    for (int i = 0; i < ref.count; ++i) {
      if (!seen.count(i)) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
    }
    throw InputError(ref_path, "shards missing from the inputs: " + missing);
  }
  std::sort(shards.begin(), shards.end(),
            [](const Shard& a, const Shard& b) { return a.index < b.index; });
  int expected_first = 0;
  for (const Shard& s : shards) {
    if (s.first != expected_first) {
      throw InputError(s.data.root + "/manifest.json", "starts at subject " +
                                                           std::to_string(s.first) + ", expected " +
                                                           std::to_string(expected_first));
    }
    expected_first += s.num;
  }
  const int total = expected_first;
  if (ref_teacher.contains("subjects") && ref_teacher["subjects"].get<int>() != total) {
    throw InputError(ref_path, "shards hold " + std::to_string(total) + " subjects, the run has " +
                                   ref_teacher["subjects"].dump());
  }
  StagingDir staging(o.out);
  const fs::path tmp = staging.path();
  for (const char* sub : {"images", "masks", "segs"}) fs::create_directories(tmp / sub);
  std::vector<DatasetEntry> entries;
  std::vector<float> latents;
  Json subjects = Json::array();
  Progress progress("merge images", [&] {
    long n = 0;
    for (const Shard& s : shards) n += static_cast<long>(s.data.entries.size());
    return n;
  }());
  for (const Shard& s : shards) {
    for (DatasetEntry e : s.data.entries) {
      const std::string file = fs::path(e.image).filename().string();
      if (fs::exists(tmp / e.image))
        throw InputError(s.data.ImagePath(e), "image name appears in two shards");
      fs::copy_file(s.data.ImagePath(e), tmp / e.image);
      if (s.data.has_masks) fs::copy_file(s.data.MaskPath(e), tmp / "masks" / file);
      if (s.data.has_segs) fs::copy_file(s.data.SegPath(e), tmp / "segs" / file);
      e.latent_row += s.first;
      entries.push_back(e);
      progress.Step();
    }
    latents.insert(latents.end(), s.data.latents.begin(), s.data.latents.end());
    for (const Json& subject : s.data.manifest["subjects"]) subjects.push_back(subject);
  }
  progress.Finish();
  WriteNpy((tmp / "latents.npy").string(), MakeNpy(latents, {total, kLatentDim}));
  WriteJsonAtomic(tmp / "dataset.json", Eg3dLabelsJson(entries));
  WriteJsonAtomic(
      tmp / "manifest.json",
      MakeDatasetManifest(ref.data.resolution, ref_teacher, ShardJson(0, 1, 0, total), entries,
                          total, subjects, ref.data.has_masks, ref.data.has_segs));
  WriteRunRecord(tmp, "make-dataset-merge", Json(o));  // inside: a kill after Publish leaves all
  staging.Publish();
  LogInfo("merged %zu shards (%d subjects, %zu images) into %s in %s", shards.size(), total,
          entries.size(), o.out.c_str(), FormatDuration(timer.Seconds()).c_str());
}

// ---------------------------------------------------------------- import

namespace {

struct ImportItem {
  std::string name;  // as in dataset.json
  CameraLabel label;
  std::string image_path, mask_path, seg_path;
};

// The companion of image `name` in `dir`: the same relative name, or the same file name, each also
// with the extension .png.
std::string CompanionPath(const std::string& dir, const std::string& name,
                          const std::string& what) {
  const fs::path rel(name);
  for (const fs::path& candidate : {rel, rel.filename()}) {
    fs::path p = fs::path(dir) / candidate;
    if (fs::is_regular_file(p)) return p.string();
    p.replace_extension(".png");
    if (fs::is_regular_file(p)) return p.string();
  }
  throw InputError((fs::path(dir) / name).string(), what + " is missing");
}

LabelImage ReadMask(const std::string& path) {
  const Image m = ReadImage(path);
  LabelImage out(m.width, m.height);
  for (int i = 0; i < m.height; ++i) {
    for (int j = 0; j < m.width; ++j) {
      out.at(i, j) =
          static_cast<uint8_t>(std::lround(255.0f * std::clamp(m.at(i, j, 0), 0.0f, 1.0f)));
    }
  }
  return out;
}

LabelImage ReadSeg(const std::string& path) {
  const LabelImage seg = ReadLabelImage(path);
  for (int i = 0; i < seg.height; ++i) {
    for (int j = 0; j < seg.width; ++j) {
      if (seg.at(i, j) > 2) {
        throw InputError(path, "segmentation value " + std::to_string(seg.at(i, j)) + " at row " +
                                   std::to_string(i) + ", column " + std::to_string(j) +
                                   " is outside {0, 1, 2}");
      }
    }
  }
  return seg;
}

void CheckSize(const std::string& path, int w, int h, int width, int height,
               const std::string& against) {
  if (w != width || h != height) {
    throw InputError(path, "size " + std::to_string(w) + "x" + std::to_string(h) +
                               " differs from " + std::to_string(width) + "x" +
                               std::to_string(height) + " of " + against);
  }
}

}  // namespace

void RunImport(const ImportOptions& o) {
  o.Check();
  LogHeading("make-dataset import");
  Timer timer;
  RequireWritableDir(fs::path(o.out).parent_path(), "out");
  RequireDir(o.images, "images folder");
  if (!o.masks.empty()) RequireDir(o.masks, "masks folder");
  if (!o.segs.empty()) RequireDir(o.segs, "segmentations folder");
  // Labels.
  const Json labels_json = ReadLabelsJson(o.labels);
  if (!labels_json.is_object() || !labels_json.contains("labels") ||
      !labels_json["labels"].is_array()) {
    throw InputError(o.labels, "not an EG3D dataset.json (no 'labels' list)");
  }
  std::vector<ImportItem> items;
  std::set<std::string> seen_names;
  for (size_t i = 0; i < labels_json["labels"].size(); ++i) {
    const Json& entry = labels_json["labels"][i];
    if (!entry.is_array() || entry.size() != 2 || !entry[0].is_string()) {
      throw InputError(o.labels, "label " + std::to_string(i) + " is not [name, [25 numbers]]");
    }
    ImportItem item;
    item.name = entry[0].get<std::string>();
    // A name is a relative path inside --images, each at most once.
    const fs::path normal = fs::path(item.name).lexically_normal();
    if (item.name.empty() || normal.is_absolute() || normal.empty() || *normal.begin() == "..") {
      throw InputError(o.labels, "label " + std::to_string(i) + ": image name '" + item.name +
                                     "' is not a relative path inside --images");
    }
    if (!seen_names.insert(normal.string()).second) {
      throw InputError(o.labels, "label " + std::to_string(i) + ": image name '" + item.name +
                                     "' appears twice");
    }
    item.label =
        ParseEg3dLabel(entry[1], o.labels, "label " + std::to_string(i) + " (" + item.name + ")");
    items.push_back(item);
  }
  if (items.empty()) throw InputError(o.labels, "holds no labels");
  // Latents.
  std::vector<float> latents;
  std::vector<uint32_t> seeds;
  int num_latents = 0;
  const std::string latent_source = o.latents.empty() ? "--seeds " + o.seeds : o.latents;
  if (!o.latents.empty()) {
    const NpyArray a = ReadNpy(o.latents);
    if (a.shape.size() != 2 || a.shape[1] != kLatentDim) {
      throw InputError(o.latents, "expected an N x 512 array of latents");
    }
    num_latents = static_cast<int>(a.shape[0]);
    latents = a.AsFloat();
    for (float v : latents) {
      if (!std::isfinite(v)) throw InputError(o.latents, "holds a non-finite latent value");
    }
  } else {
    seeds = ParseSeedList(o.seeds, "seeds");
    num_latents = static_cast<int>(seeds.size());
    for (uint32_t s : seeds) {
      for (double v : LatentFromSeed(s)) latents.push_back(static_cast<float>(v));
    }
  }
  if (num_latents == 0 || items.size() % num_latents != 0) {
    throw InputError(latent_source, std::to_string(num_latents) + " latents do not match the " +
                                        std::to_string(items.size()) + " labels of " + o.labels +
                                        " (it must hold the same number of views per latent)");
  }
  const int views = static_cast<int>(items.size()) / num_latents;
  // Validate every file before writing anything.
  int width = 0, height = 0;
  {
    Progress progress("validate", static_cast<long>(items.size()));
    for (ImportItem& item : items) {
      item.image_path = (fs::path(o.images) / item.name).string();
      RequireFile(item.image_path, "image");
      const Image img = ReadImage(item.image_path);
      if (img.channels < 3) throw InputError(item.image_path, "is not an RGB image");
      if (width == 0) {
        width = img.width;
        height = img.height;
        if (width != height) throw InputError(item.image_path, "is not square (EG3D datasets are)");
      }
      CheckSize(item.image_path, img.width, img.height, width, height, items.front().image_path);
      if (!o.masks.empty()) {
        item.mask_path = CompanionPath(o.masks, item.name, "mask");
        const LabelImage m = ReadMask(item.mask_path);
        CheckSize(item.mask_path, m.width, m.height, img.width, img.height, item.image_path);
      }
      if (!o.segs.empty()) {
        item.seg_path = CompanionPath(o.segs, item.name, "segmentation");
        const LabelImage s = ReadSeg(item.seg_path);
        CheckSize(item.seg_path, s.width, s.height, img.width, img.height, item.image_path);
      }
      progress.Step();
    }
  }
  // Convert.
  StagingDir staging(o.out);
  const fs::path tmp = staging.path();
  const bool has_segs = !o.segs.empty();
  for (const char* sub : {"images", "masks", "segs"}) {
    if (std::string(sub) != "segs" || has_segs) fs::create_directories(tmp / sub);
  }
  std::vector<DatasetEntry> entries;
  Progress progress("import", static_cast<long>(items.size()));
  for (size_t k = 0; k < items.size(); ++k) {
    const ImportItem& item = items[k];
    const Image img = ReadImage(item.image_path);
    LabelImage seg;
    if (has_segs) seg = ReadSeg(item.seg_path);
    LabelImage mask;
    if (!o.masks.empty()) {
      mask = ReadMask(item.mask_path);
    } else {
      mask = LabelImage(seg.width, seg.height);
      for (size_t p = 0; p < seg.data.size(); ++p) mask.data[p] = seg.data[p] > 0 ? 255 : 0;
    }
    Image rgb(img.width, img.height, 3);
    for (int i = 0; i < img.height; ++i) {
      for (int j = 0; j < img.width; ++j) {
        const float a = mask.at(i, j) / 255.0f;
        for (int c = 0; c < 3; ++c) rgb.at(i, j, c) = img.at(i, j, c) * a + (1.0f - a);
      }
    }
    DatasetEntry e;
    e.image = DatasetImageName(static_cast<long>(k));
    e.label = item.label;
    e.latent_row = static_cast<int>(k) / views;
    e.seed = seeds.empty() ? 0u : seeds[e.latent_row];
    YawPitchDeg(FromLabel(item.label), &e.yaw_deg, &e.pitch_deg);
    const std::string file = fs::path(e.image).filename().string();
    WriteImage((tmp / e.image).string(), rgb);
    WriteLabelImage((tmp / "masks" / file).string(), mask);
    if (has_segs) WriteLabelImage((tmp / "segs" / file).string(), seg);
    entries.push_back(e);
    progress.Step();
  }
  progress.Finish();
  WriteNpy((tmp / "latents.npy").string(), MakeNpy(latents, {num_latents, kLatentDim}));
  WriteJsonAtomic(tmp / "dataset.json", Eg3dLabelsJson(entries));
  Json teacher{{"name", "import"},
               {"images", o.images},
               {"labels", o.labels},
               {"latents", o.latents.empty() ? Json() : Json(o.latents)},
               {"seeds", o.seeds.empty() ? Json() : Json(o.seeds)},
               {"views", views},
               {"background", "white, composited with the mask"}};
  Json subjects = Json::array();
  for (int i = 0; i < num_latents; ++i) {
    subjects.push_back({{"seed", seeds.empty() ? Json() : Json(seeds[i])}});
  }
  WriteJsonAtomic(tmp / "manifest.json",
                  MakeDatasetManifest(width, teacher, ShardJson(0, 1, 0, num_latents), entries,
                                      num_latents, subjects, true, has_segs));
  WriteRunRecord(tmp, "make-dataset-import", Json(o));  // inside: a kill after Publish leaves all
  staging.Publish();
  LogInfo("imported %zu images (%d latents, %d views each) into %s in %s", entries.size(),
          num_latents, views, o.out.c_str(), FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh
