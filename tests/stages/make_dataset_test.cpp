// make-dataset stages: captures, teacher datasets, shards and merge, import and its errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/npy.h"
#include "base/rng.h"
#include "base/shard.h"
#include "io/dataset.h"
#include "io/formats.h"
#include "stages/capture.h"
#include "stages/import.h"
#include "stages/merge.h"
#include "stages/teacher.h"
#include "test_util.h"

namespace gh {
namespace {

std::string Bytes(const fs::path& p) { return ReadText(p); }

stages::TeacherOptions SmallTeacher(const fs::path& out) {
  auto o = test::OptionsWith<stages::TeacherOptions>(
      R"({"subjects": 3, "views": 2, "res": 24, "seed": 40, "preview": false})");
  o.out = out.string();
  return o;
}

fs::path SharedDatasetPath() {
  return fs::temp_directory_path() / ("gh_teacher_shared_" + std::to_string(::getpid()));
}
// A dataset made once for the import and merge tests, removed when the tests end.
const fs::path& SharedDataset() {
  static const fs::path dir = [] {
    const fs::path d = SharedDatasetPath();
    fs::remove_all(d);
    stages::Teacher::Run(SmallTeacher(d));
    return d;
  }();
  return dir;
}
class SharedDatasetCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(SharedDatasetPath(), ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new SharedDatasetCleanup);

TEST(Shards, RangesAreDisjointAndComplete) {
  for (int subjects : {1, 7, 10}) {
    for (int count = 1; count <= subjects; ++count) {
      int next = 0;
      for (int i = 0; i < count; ++i) {
        int first = 0, num = 0;
        ShardRange(subjects, i, count, &first, &num);
        EXPECT_EQ(first, next);
        EXPECT_GE(num, 1);
        next = first + num;
      }
      EXPECT_EQ(next, subjects);
    }
  }
  int i = 0, n = 0;
  ParseShard("2/5", &i, &n);
  EXPECT_EQ(i, 2);
  EXPECT_EQ(n, 5);
  for (const char* bad : {"5/5", "-1/2", "1/0", "a/b", "1/2x", "3"}) {
    EXPECT_THROW(ParseShard(bad, &i, &n), OptionError) << bad;
  }
}

TEST(MakeDatasetOptions, ChecksNameTheBadField) {
  auto field_of = [](auto options) {
    try {
      options.Check();
    } catch (const OptionError& e) {
      return e.field();
    }
    return std::string("(none)");
  };
  stages::TeacherOptions t;
  EXPECT_EQ(field_of(t), "(none)");
  t.res = 4;
  EXPECT_EQ(field_of(t), "res");
  t = stages::TeacherOptions{};
  t.shard = "3/3";
  EXPECT_EQ(field_of(t), "shard");
  t = stages::TeacherOptions{};
  t.views = 0;
  EXPECT_EQ(field_of(t), "views");
  stages::CaptureOptions c;
  EXPECT_EQ(field_of(c), "(none)");
  c.cameras = 8;
  EXPECT_EQ(field_of(c), "cameras");
  stages::ImportOptions im;
  im.images = "a";
  im.labels = "b";
  im.out = "/nonexistent/c";
  im.segs = "d";
  EXPECT_EQ(field_of(im), "seeds");  // neither latents nor seeds
  im.seeds = "0-3";
  EXPECT_EQ(field_of(im), "(none)");
  im.latents = "z.npy";
  EXPECT_EQ(field_of(im), "latents");  // both
  stages::MergeOptions m;
  m.out = "x";
  EXPECT_EQ(field_of(m), "inputs");
}

TEST(Capture, EveryCameraSeesTheHead) {
  test::TempDir tmp;
  auto o = test::OptionsWith<stages::CaptureOptions>(
      R"({"subjects": 1, "cameras": 16, "res": 40, "head_mesh_res": 32, "preview": true})");
  o.out = (tmp / "cap").string();
  stages::Capture::Run(o);
  const fs::path subject = tmp / "cap" / "subject_000";
  const Json m = io::ReadManifest(subject / "manifest.json", io::kCaptureFormat);
  EXPECT_EQ(m["seed"].get<uint32_t>(), o.seed);
  EXPECT_TRUE(m["style"].contains("hair_length"));
  const std::vector<KrtCamera> krt = ReadKrt((subject / "cameras.krt").string());
  ASSERT_EQ(krt.size(), 16u);
  ASSERT_EQ(m["cameras"].size(), 16u);
  double min_height = 1e9, max_height = -1e9;
  for (const KrtCamera& k : krt) {
    const Camera cam = CameraFromKrt(k, o.res, o.res);
    Eigen::Vector2d px;
    ASSERT_TRUE(ProjectToPixel(cam, o.res, o.res, Eigen::Vector3d(0, 0.02, 0), &px));
    EXPECT_GT(px.x(), 0.25 * o.res);
    EXPECT_LT(px.x(), 0.75 * o.res);
    EXPECT_GT(px.y(), 0.25 * o.res);
    EXPECT_LT(px.y(), 0.75 * o.res);
    const LabelImage seg = ReadLabelImage((subject / "seg" / (k.name + ".png")).string());
    int head = 0;
    for (uint8_t v : seg.data) {
      ASSERT_LE(v, 2);
      head += v > 0;
    }
    EXPECT_GT(head, 0.2 * o.res * o.res) << k.name;
    min_height = std::min(min_height, cam.CentreInWorld().y());
    max_height = std::max(max_height, cam.CentreInWorld().y());
  }
  EXPECT_LT(min_height, 0.0);  // cameras below the head's centre ...
  EXPECT_GT(max_height, 2.0);  // ... and above it
  const TriMesh head = ReadMesh((subject / "head.obj").string());
  EXPECT_EQ(AnalyseTopology(head).num_boundary_loops, 0);
  EXPECT_TRUE(fs::is_regular_file(tmp / "cap" / "preview.png"));
}

TEST(TeacherDataset, IsInTheEg3dFormatAndReadsBack) {
  const fs::path dir = SharedDataset();
  const Json labels = ReadJson(dir / "dataset.json");
  ASSERT_TRUE(labels.is_object());
  ASSERT_EQ(labels.size(), 1u);  // only "labels", as EG3D writes it
  ASSERT_EQ(labels["labels"].size(), 6u);
  for (size_t i = 0; i < labels["labels"].size(); ++i) {
    const Json& item = labels["labels"][i];
    ASSERT_TRUE(item.is_array());
    ASSERT_EQ(item.size(), 2u);
    EXPECT_EQ(item[0].get<std::string>(), io::DatasetImageName(static_cast<long>(i)));
    ASSERT_EQ(item[1].size(), 25u);
    for (const Json& v : item[1]) EXPECT_TRUE(v.is_number());
  }
  const io::Dataset d = io::ReadDataset(dir.string());
  EXPECT_EQ(d.resolution, 24);
  EXPECT_EQ(d.num_latents, 3);
  ASSERT_EQ(d.entries.size(), 6u);
  for (const io::DatasetEntry& e : d.entries) {
    EXPECT_EQ(e.seed, 40u + e.latent_row);
    double yaw = 0, pitch = 0;
    YawPitchDeg(FromLabel(e.label), &yaw, &pitch);
    EXPECT_NEAR(yaw, e.yaw_deg, 1e-3);
    EXPECT_NEAR(pitch, e.pitch_deg, 1e-3);
    EXPECT_NEAR(e.label[16], kDefaultFocalNorm, 1e-6);
    const Image img = ReadImage(d.ImagePath(e));
    EXPECT_EQ(img.width, 24);
    const LabelImage seg = ReadLabelImage(d.SegPath(e)), mask = ReadLabelImage(d.MaskPath(e));
    for (size_t p = 0; p < seg.data.size(); ++p) EXPECT_EQ(seg.data[p] > 0, mask.data[p] >= 128);
  }
  const std::vector<double> z = LatentFromSeed(41);
  for (int k = 0; k < kLatentDim; ++k)
    EXPECT_EQ(d.latents[kLatentDim + k], static_cast<float>(z[k]));
  const Json m = d.manifest;
  EXPECT_EQ(m["teacher"]["name"], "procedural");
  EXPECT_EQ(m["subjects"].size(), 3u);
}

TEST(TeacherDataset, ShardsMergeToTheSameDatasetAsOneRun) {
  test::TempDir tmp;
  const fs::path single = SharedDataset();
  std::vector<std::string> shards;
  for (const char* s : {"1/2", "0/2"}) {
    stages::TeacherOptions o = SmallTeacher(tmp / (std::string("shard") + s[0]));
    o.shard = s;
    stages::Teacher::Run(o);
    shards.push_back(o.out);
  }
  EXPECT_EQ(io::ReadDataset(shards[0]).entries.size(), 4u);  // shard 1 of 2: subjects 1 and 2
  stages::MergeOptions m;
  m.inputs = shards;
  m.out = (tmp / "merged").string();
  stages::Merge::Run(m);
  for (const char* f : {"dataset.json", "manifest.json", "latents.npy"}) {
    EXPECT_EQ(Bytes(tmp / "merged" / f), Bytes(single / f)) << f;
  }
  for (const io::DatasetEntry& e : io::ReadDataset(single.string()).entries) {
    const std::string file = fs::path(e.image).filename().string();
    for (const char* sub : {"images", "masks", "segs"}) {
      EXPECT_EQ(Bytes(tmp / "merged" / sub / file), Bytes(single / sub / file))
          << sub << "/" << file;
    }
  }
  // Incomplete, duplicated or mismatched shards are refused.
  stages::MergeOptions missing{{shards[0]}, (tmp / "m1").string()};
  EXPECT_THROW(stages::Merge::Run(missing), InputError);
  stages::MergeOptions twice{{shards[0], shards[0]}, (tmp / "m2").string()};
  EXPECT_THROW(stages::Merge::Run(twice), InputError);
  stages::TeacherOptions other = SmallTeacher(tmp / "other");
  other.shard = "0/2";
  other.res = 32;
  stages::Teacher::Run(other);
  stages::MergeOptions mismatch{{shards[0], other.out}, (tmp / "m3").string()};
  EXPECT_THROW(stages::Merge::Run(mismatch), InputError);
  for (const char* out : {"m1", "m2", "m3"}) EXPECT_FALSE(fs::exists(tmp / out));
}

// ---------------------------------------------------------------- import

class Import : public ::testing::Test {
 protected:
  void SetUp() override {
    // An export in EG3D / PanoHead style: images under names of their own, labels, masks, segs.
    const io::Dataset d = io::ReadDataset(SharedDataset().string());
    Json labels = Json::array();
    for (size_t i = 0; i < d.entries.size(); ++i) {
      const std::string name =
          "seed" + std::to_string(d.entries[i].seed) + "_" + std::to_string(i) + ".png";
      fs::create_directories(tmp_ / "src" / "images");
      fs::create_directories(tmp_ / "src" / "masks");
      fs::create_directories(tmp_ / "src" / "segs");
      fs::copy_file(d.ImagePath(d.entries[i]), tmp_ / "src" / "images" / name);
      fs::copy_file(d.MaskPath(d.entries[i]), tmp_ / "src" / "masks" / name);
      fs::copy_file(d.SegPath(d.entries[i]), tmp_ / "src" / "segs" / name);
      Json values = Json::array();
      for (float v : d.entries[i].label) values.push_back(v);
      labels.push_back(Json::array({name, values}));
      names_.push_back(name);
    }
    labels_ = Json{{"labels", labels}};
    WriteJsonAtomic(tmp_ / "src" / "dataset.json", labels_);
  }
  stages::ImportOptions Options() const {
    stages::ImportOptions o;
    o.images = (tmp_ / "src" / "images").string();
    o.labels = (tmp_ / "src" / "dataset.json").string();
    o.masks = (tmp_ / "src" / "masks").string();
    o.segs = (tmp_ / "src" / "segs").string();
    o.seeds = "40-42";
    o.out = (tmp_ / "out").string();
    return o;
  }
  // Runs the import, expects an InputError mentioning `needle`, and that nothing was left behind.
  void ExpectError(const stages::ImportOptions& o, const std::string& needle) {
    try {
      stages::Import::Run(o);
      ADD_FAILURE() << "no error, expected one about " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(o.out));
    EXPECT_FALSE(fs::exists(o.out + ".partial"));
  }
  test::TempDir tmp_;
  Json labels_;
  std::vector<std::string> names_;
};

TEST_F(Import, ConvertsAValidExport) {
  stages::Import::Run(Options());
  const io::Dataset d = io::ReadDataset((tmp_ / "out").string());
  const io::Dataset src = io::ReadDataset(SharedDataset().string());
  ASSERT_EQ(d.entries.size(), src.entries.size());
  EXPECT_EQ(d.num_latents, 3);
  EXPECT_EQ(d.latents, src.latents);
  for (size_t i = 0; i < d.entries.size(); ++i) {
    EXPECT_EQ(d.entries[i].latent_row, src.entries[i].latent_row);
    EXPECT_EQ(d.entries[i].seed, src.entries[i].seed);
    EXPECT_EQ(d.entries[i].label, src.entries[i].label);
    EXPECT_EQ(ReadLabelImage(d.SegPath(d.entries[i])).data,
              ReadLabelImage(src.SegPath(src.entries[i])).data);
  }
  // Latents from a file work the same; without masks the mask comes from the segmentation.
  NpyArray z = MakeNpy(src.latents, {3, kLatentDim});
  WriteNpy((tmp_ / "z.npy").string(), z);
  stages::ImportOptions o = Options();
  o.seeds.clear();
  o.latents = (tmp_ / "z.npy").string();
  o.masks.clear();
  o.out = (tmp_ / "out2").string();
  stages::Import::Run(o);
  const io::Dataset d2 = io::ReadDataset(o.out);
  EXPECT_EQ(d2.latents, src.latents);
  const LabelImage m = ReadLabelImage(d2.MaskPath(d2.entries[0]));
  const LabelImage s = ReadLabelImage(d2.SegPath(d2.entries[0]));
  for (size_t p = 0; p < m.data.size(); ++p) EXPECT_EQ(m.data[p], s.data[p] ? 255 : 0);
}

TEST_F(Import, MissingImage) {
  fs::remove(tmp_ / "src" / "images" / names_[3]);
  ExpectError(Options(), names_[3]);
}

TEST_F(Import, UnreadableImage) {
  std::ofstream(tmp_ / "src" / "images" / names_[2], std::ios::trunc) << "not a png";
  ExpectError(Options(), names_[2]);
}

TEST_F(Import, SizeMismatchBetweenImageAndMask) {
  WriteLabelImage((tmp_ / "src" / "masks" / names_[1]).string(), LabelImage(20, 24, 255));
  ExpectError(Options(), "masks/" + names_[1]);
}

TEST_F(Import, SizeMismatchBetweenImageAndSegmentation) {
  WriteLabelImage((tmp_ / "src" / "segs" / names_[4]).string(), LabelImage(24, 23, 1));
  ExpectError(Options(), "segs/" + names_[4]);
}

TEST_F(Import, LabelsThatAreNot25Numbers) {
  Json bad = labels_;
  bad["labels"][2][1].erase(24);
  WriteJsonAtomic(tmp_ / "src" / "dataset.json", bad);
  ExpectError(Options(), "not 25 numbers");
  bad = labels_;
  bad["labels"][5][1][7] = "x";
  WriteJsonAtomic(tmp_ / "src" / "dataset.json", bad);
  ExpectError(Options(), "not a number");
  WriteTextAtomic(tmp_ / "src" / "dataset.json",
                  "{\"labels\": [[\"" + names_[0] +
                      "\", [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2.7, 0, 0, 0, " +
                      "1, 4.26, 0, 0.5, 0, 4.26, 0.5, 0, 0, 1e999]]]}");
  stages::ImportOptions o = Options();
  o.seeds = "40";
  ExpectError(o, "dataset.json");
}

TEST_F(Import, SegmentationValuesOutside012) {
  LabelImage seg = ReadLabelImage((tmp_ / "src" / "segs" / names_[0]).string());
  seg.at(3, 4) = 7;
  WriteLabelImage((tmp_ / "src" / "segs" / names_[0]).string(), seg);
  ExpectError(Options(), "outside {0, 1, 2}");
}

TEST_F(Import, LatentCountThatDoesNotMatch) {
  stages::ImportOptions o = Options();
  o.seeds = "40-43";  // 4 latents for 6 labels
  ExpectError(o, "4 latents do not match the 6 labels");
  WriteNpy((tmp_ / "z5.npy").string(),
           MakeNpy(std::vector<float>(5 * kLatentDim, 0.1f), {5, kLatentDim}));
  o.seeds.clear();
  o.latents = (tmp_ / "z5.npy").string();
  ExpectError(o, "z5.npy");
}

}  // namespace
}  // namespace gh
