// The viewer page of `render --viewer` and `swap --viewer`, in a real browser: Debian's Chromium,
// headless, driven by viewer/test/drive.mjs (playwright-core). The page's pictures are compared
// with our own renders of the same heads and cameras. Without a browser the tests skip, saying why.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "base/log.h"
#include "viewer_fixture.h"

namespace gh {
namespace {

namespace fs = std::filesystem;
using test::Json;

// Thresholds, from the measurements in README.md ("Viewer"): the viewer's home view of a head
// against our render; the controls (wrong scale, colour convention, field of view) stay below.
constexpr double kMinPsnrDb = 30.0;

class ViewerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ =
        new fs::path(fs::temp_directory_path() / ("gh_viewer_test_" + std::to_string(getpid())));
    report_ = new Json();
    skip_ = new std::string();
    error_ = new std::string();
    try {
      Prepare();
    } catch (const std::exception& e) {
      *error_ = e.what();
    }
  }
  static void TearDownTestSuite() {
    if (!std::getenv("GH_KEEP_TEST_DIRS")) fs::remove_all(*root_);
    delete root_;
    delete report_;
    delete skip_;
    delete error_;
  }
  void SetUp() override {
    if (!skip_->empty()) GTEST_SKIP() << *skip_;
    ASSERT_TRUE(error_->empty()) << *error_;
  }

  static void Prepare();
  static void Fail(const std::string& what) { throw std::runtime_error(what); }

  static const Json& Page(const std::string& name) {
    for (const Json& p : (*report_)["pages"])
      if (p["name"] == name) return p;
    Fail("no page " + name + " in the report");
    return *report_;
  }
  static const Json& Shot(const std::string& page, const std::string& shot) {
    const Json& p = Page(page);
    if (p.contains("failure")) Fail(page + ": " + p["failure"].get<std::string>());
    if (!p["shots"].contains(shot)) Fail(page + ": no shot " + shot);
    return p["shots"][shot];
  }
  static Image ShotImage(const std::string& name) {
    return ReadImage((*root_ / "shots" / (name + ".png")).string());
  }
  static Image Ours(const std::string& rel) { return ReadImage((*root_ / rel).string()); }
  static LabelImage Labels(int seed) {
    char rel[64];
    std::snprintf(rel, sizeof(rel), "render/seed%04d/yaw+000_labels.png", seed);
    return ReadLabelImage((*root_ / rel).string());
  }

  static fs::path* root_;
  static Json* report_;
  static std::string* skip_;
  static std::string* error_;
};
fs::path* ViewerTest::root_ = nullptr;
Json* ViewerTest::report_ = nullptr;
std::string* ViewerTest::skip_ = nullptr;
std::string* ViewerTest::error_ = nullptr;

void ViewerTest::Prepare() {
  const std::string node = GH_NODE;
  if (node.empty() || !GH_VIEWER_BUILT) {
    *skip_ = "the viewer page is not built (needs Node.js >= 20.19 and npm at configure time)";
    return;
  }
  const char* env = std::getenv("GH_CHROMIUM");
  const std::string chromium = env && *env ? env : "/usr/bin/chromium";
  if (!fs::exists(chromium)) {
    *skip_ = "no Chromium at " + chromium + " (scripts/install-deps.sh installs Debian's chromium)";
    return;
  }
  fs::remove_all(*root_);
  fs::create_directories(*root_);
  const fs::path run = test::TrainTinyGenerator(*root_ / "train");
  int rc = 0;
  const std::string common = " --network '" + run.string() + "' --res " +
                             std::to_string(test::kViewRes) + " --threads 2 --viewer";
  // Yaw 45 too: the page's orbit is checked against it.
  std::string log = test::RunTool(
      "render",
      "--seeds 0-1 --yaws 0,45 --no-normals --out '" + (*root_ / "render").string() + "'" + common,
      &rc);
  if (rc != 0) Fail("render --viewer failed: " + log);
  if (log.find("python3 -m http.server") == std::string::npos) Fail("render log: " + log);
  log = test::RunTool("swap",
                      "--face-seed 0 --hair-seed 1 --cfg 0,1 --yaws 0 --out '" +
                          (*root_ / "swap").string() + "'" + common,
                      &rc);
  if (rc != 0) Fail("swap --viewer failed: " + log);

  // Controls: the same head made wrong in ways a viewer or an exporter could get it wrong.
  const fs::path render = *root_ / "render";
  test::MakeVariant(render, *root_ / "wrong_scale", [](Json& m, const fs::path& page) {
    test::EditPlys(m["heads"][0], page, [](splat::GaussianCloud& c) {
      for (float& s : c.scales) s *= 2.0f;
    });
  });
  test::MakeVariant(render, *root_ / "wrong_colour", [](Json& m, const fs::path& page) {
    // f_dc holding the colour itself rather than its SH coefficient.
    test::EditPlys(m["heads"][0], page, [](splat::GaussianCloud& c) {
      for (float& v : c.rgb) v = static_cast<float>(0.5 + splat::kShC0 * v);
    });
  });
  test::MakeVariant(render, *root_ / "wrong_fov", [](Json& m, const fs::path&) {
    // The focal length taken relative to the canvas width instead of its height.
    for (int k : {0, 4})
      m["camera"]["intrinsics"][k] =
          m["camera"]["intrinsics"][k].get<double>() * test::kCanvasWidth / test::kViewRes;
  });
  // Broken inputs: a missing hair part, a truncated face part.
  test::MakeVariant(render, *root_ / "missing", [](Json& m, const fs::path& page) {
    fs::remove(page / m["heads"][0]["hair"].get<std::string>());
  });
  test::MakeVariant(render, *root_ / "corrupt", [](Json& m, const fs::path& page) {
    const fs::path ply = page / m["heads"][0]["face"].get<std::string>();
    fs::resize_file(ply, fs::file_size(ply) / 2);
  });

  auto page = [&](const std::string& name, Json actions) {
    return Json{{"name", name},
                {"root", (*root_ / name).string()},
                {"path", "viewer/index.html"},
                {"actions", actions}};
  };
  auto shot = [](const std::string& name) { return Json{{"shot", name}}; };
  Json pages = Json::array();
  pages.push_back(page("render", {shot("home"),
                                  {{"select", {"#hair", "1"}}},
                                  shot("face0_hair1"),
                                  {{"select", {"#hair", "0"}}},
                                  {{"check", {"#hide-hair", true}}},
                                  shot("hair_hidden"),
                                  {{"check", {"#hide-hair", false}}},
                                  {{"check", {"#hide-face", true}}},
                                  shot("face_hidden"),
                                  {{"check", {"#hide-face", false}}},
                                  {{"drag", {-test::kOrbitDragPx, 0}}},
                                  shot("orbit"),
                                  {{"click", "#home"}},
                                  shot("home_again"),
                                  {{"click", "#heads li:nth-child(2) button"}},
                                  shot("seed1")}));
  pages.push_back(page("swap", {shot("swap_face_source"),
                                {{"select", {"#hair", "1"}}},
                                shot("swap_omega1"),
                                {{"select", {"#omega", "0"}}},
                                shot("swap_omega0")}));
  for (const char* name : {"wrong_scale", "wrong_colour", "wrong_fov", "missing", "corrupt"})
    pages.push_back(page(name, {shot(name)}));
  const Json spec = {{"chromium", chromium},
                     {"viewport", {test::kPanelWidth + test::kCanvasWidth, test::kViewRes}},
                     {"timeout_ms", 60000},
                     {"pages", pages}};
  WriteJsonAtomic(*root_ / "spec.json", spec);
  rc = test::RunCommand("'" + node + "' '" GH_SOURCE_DIR "/viewer/test/drive.mjs' '" +
                            (*root_ / "spec.json").string() + "' '" + (*root_ / "shots").string() +
                            "'",
                        &log);
  if (rc == 77) {
    *skip_ = "browser not available: " + log;
    return;
  }
  if (rc != 0) Fail("drive.mjs failed (" + std::to_string(rc) + "): " + log);
  *report_ = ReadJson(*root_ / "shots" / "report.json");
}

TEST_F(ViewerTest, PagesLoadWithoutConsoleErrorsOrNetworkAndSayHowManyGaussians) {
  for (const char* name : {"render", "swap", "wrong_scale", "wrong_colour", "wrong_fov"}) {
    const Json& p = Page(name);
    EXPECT_FALSE(p.contains("failure")) << name << ": " << p.value("failure", "");
    EXPECT_TRUE(p["console_errors"].empty()) << name << ": " << p["console_errors"].dump();
    EXPECT_TRUE(p["external_requests"].empty()) << name << ": " << p["external_requests"].dump();
  }
  const Json& home = Shot("render", "home");
  EXPECT_EQ(home["state"], "ready");
  const splat::GaussianCloud face =
      splat::ReadGaussianPly((*root_ / "render/seed0000/gaussians_face.ply").string());
  const splat::GaussianCloud hair =
      splat::ReadGaussianPly((*root_ / "render/seed0000/gaussians_hair.ply").string());
  EXPECT_EQ(home["shown"]["face"].get<size_t>(), face.size());
  EXPECT_EQ(home["shown"]["hair"].get<size_t>(), hair.size());
  const std::string text = home["count_text"];
  // "2,048 Gaussians shown (face 1,024, hair 1,024)"
  auto grouped = [](size_t n) {
    std::string digits = std::to_string(n);
    for (int i = static_cast<int>(digits.size()) - 3; i > 0; i -= 3) digits.insert(i, ",");
    return digits;
  };
  EXPECT_EQ(text.rfind(grouped(face.size() + hair.size()) + " Gaussians shown (face " +
                           grouped(face.size()) + ", hair " + grouped(hair.size()) + ")",
                       0),
            0u)
      << text;
  const double first_frame_ms = home["first_frame_ms"].get<double>();
  EXPECT_GT(first_frame_ms, 0.0);
  RecordProperty("first_frame_ms", static_cast<int>(first_frame_ms));
  std::printf("first frame %.0f ms after opening the page (%s)\n", first_frame_ms, text.c_str());
}

TEST_F(ViewerTest, HomeViewMatchesOurYaw0RenderAndTheControlsDoNot) {
  const Image ours = Ours("render/seed0000/yaw+000_rgb.png");
  const Image alpha = Ours("render/seed0000/yaw+000_alpha.png");
  const Image viewer = ShotImage("home");
  ASSERT_EQ(viewer.width, test::kViewRes);
  ASSERT_EQ(viewer.height, test::kViewRes);
  // The head covers the area our alpha says: a pixel darker than the white background by 6% has
  // alpha > 0.06, and one with alpha > 0.5 is that dark unless its colour is near white.
  const double area_viewer = test::ForegroundArea(viewer);
  const double area_ours = test::CountAbove(alpha, 0.5f);
  const double area_ours_max = test::CountAbove(alpha, 0.06f);
  EXPECT_GT(area_viewer, 0.97 * area_ours);
  EXPECT_LT(area_viewer, 1.03 * area_ours_max);
  const double psnr = test::Psnr(viewer, ours);
  std::printf(
      "PSNR viewer vs our yaw+000_rgb.png: %.2f dB; foreground %.0f px, our alpha > 0.5: %.0f px, "
      "> 0.06: %.0f px\n",
      psnr, area_viewer, area_ours, area_ours_max);
  RecordProperty("psnr_db", std::to_string(psnr));
  EXPECT_GT(psnr, kMinPsnrDb);
  for (const char* control : {"wrong_scale", "wrong_colour", "wrong_fov"}) {
    const double p = test::Psnr(ShotImage(control), ours);
    std::printf("PSNR %s: %.2f dB, foreground %ld px\n", control, p,
                test::ForegroundArea(ShotImage(control)));
    EXPECT_LT(p, kMinPsnrDb) << control << " would pass the threshold";
  }
  // Seed 1 picked in the list of heads.
  const double seed1_psnr = test::Psnr(ShotImage("seed1"), Ours("render/seed0001/yaw+000_rgb.png"));
  std::printf("PSNR seed 1 (picked in the list) vs its yaw+000_rgb.png: %.2f dB\n", seed1_psnr);
  EXPECT_GT(seed1_psnr, kMinPsnrDb);
  // The swap page's views agree with swap's own renders of the same heads.
  const fs::path swap_dir = *root_ / "swap" / "face0000_hair0001";
  for (const auto& [shot, file] :
       {std::pair<std::string, std::string>{"swap_face_source", "face_source_yaw+000_rgb.png"},
        {"swap_omega1", "swap_cfg1.00_yaw+000_rgb.png"},
        {"swap_omega0", "swap_cfg0.00_yaw+000_rgb.png"}}) {
    const double p = test::Psnr(ShotImage(shot), ReadImage((swap_dir / file).string()));
    std::printf("PSNR %s vs %s: %.2f dB\n", shot.c_str(), file.c_str(), p);
    EXPECT_GT(p, kMinPsnrDb) << shot;
  }
}

TEST_F(ViewerTest, OrbitingTurnsTheHeadAsOurYawAndHomeComesBack) {
  const Image yaw45 = Ours("render/seed0000/yaw+045_rgb.png");
  const double orbit_psnr = test::Psnr(ShotImage("orbit"), yaw45);
  const double home_psnr = test::Psnr(ShotImage("home"), yaw45);
  std::printf("after a 45-degree drag: PSNR vs our yaw+045_rgb.png %.2f dB (home view: %.2f dB)\n",
              orbit_psnr, home_psnr);
  EXPECT_GT(orbit_psnr, kMinPsnrDb);
  EXPECT_LT(home_psnr, kMinPsnrDb);
  EXPECT_GT(test::Psnr(ShotImage("home_again"), ShotImage("home")), 45.0);
}

TEST_F(ViewerTest, AnotherHairstyleChangesTheHairAndKeepsTheFace) {
  const LabelImage seg0 = Labels(0), seg1 = Labels(1);
  const Image home = ShotImage("home"), swapped = ShotImage("face0_hair1");
  // Hair: hair in either head's label render; face: face in both (no hair over it in either).
  auto hair = [&](int y, int x) { return seg0.at(y, x) == 2 || seg1.at(y, x) == 2; };
  auto face = [&](int y, int x) { return seg0.at(y, x) == 1 && seg1.at(y, x) == 1; };
  long hair_px = 0, face_px = 0;
  const double hair_change = test::MeanDiff(home, swapped, hair, &hair_px);
  const double face_change = test::MeanDiff(home, swapped, face, &face_px);
  std::printf("hair %ld px change %.4f, face %ld px change %.4f\n", hair_px, hair_change, face_px,
              face_change);
  ASSERT_GT(hair_px, 100);
  ASSERT_GT(face_px, 100);
  EXPECT_GT(hair_change, 0.03);
  EXPECT_LT(face_change, 0.01);
  EXPECT_GT(hair_change, 5 * face_change);
  EXPECT_EQ(Shot("render", "face0_hair1")["state"], "ready");
}

TEST_F(ViewerTest, HidingTheHairLeavesTheFace) {
  const LabelImage seg = Labels(0);
  const Image home = ShotImage("home"), no_hair = ShotImage("hair_hidden");
  // The face, 4 px or more from the hairline (where the hair's own edge blends into it).
  const std::vector<bool> near_hair = test::NearLabel(seg, 2, 4);
  auto face = [&](int y, int x) {
    return seg.at(y, x) == 1 && !near_hair[static_cast<size_t>(y) * seg.width + x];
  };
  const double face_change = test::MeanDiff(home, no_hair, face);
  std::printf("hair hidden: face change %.4f\n", face_change);
  EXPECT_LT(face_change, 0.01);
  const Json& shot = Shot("render", "hair_hidden");
  EXPECT_EQ(shot["shown"]["hair"].get<int>(), 0);
  EXPECT_GT(shot["shown"]["face"].get<int>(), 0);
  EXPECT_NE(shot["count_text"].get<std::string>().find("hair hidden"), std::string::npos);
  // Without its hair the head covers less, and no hair pixel keeps its colour.
  EXPECT_LT(test::ForegroundArea(no_hair), test::ForegroundArea(home));
  const Image no_face = ShotImage("face_hidden");
  EXPECT_LT(test::ForegroundArea(no_face), test::ForegroundArea(home));
  EXPECT_EQ(Shot("render", "face_hidden")["shown"]["face"].get<int>(), 0);
}

TEST_F(ViewerTest, MissingOrCorruptPlyShowsAVisibleError) {
  for (const auto& [name, words] :
       {std::pair<std::string, std::string>{"missing", "404"}, {"corrupt", "truncated"}}) {
    const Json& shot = Shot(name, name);
    EXPECT_EQ(shot["state"], "error") << name;
    EXPECT_TRUE(shot["error_visible"].get<bool>()) << name;
    const std::string text = shot["error_text"];
    EXPECT_NE(text.find(".ply"), std::string::npos) << text;
    EXPECT_NE(text.find(words), std::string::npos) << text;
    // The message is on screen: the canvas area shows the red error box, not a blank canvas.
    const Image image = ShotImage(name);
    long red = 0;
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x)
        red += image.at(y, x, 0) > 0.7f && image.at(y, x, 1) < 0.25f && image.at(y, x, 2) < 0.25f;
    EXPECT_GT(red, 50) << name;
  }
}

}  // namespace
}  // namespace gh
