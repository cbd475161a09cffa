// Training: a tiny run overfits one subject, resume equals an unbroken run, bad inputs refused.
// (Resume edge cases, divergence and snapshot corruption: hardening_test.cpp.)
#include "model/train.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <iterator>
#include <thread>
#include <type_traits>

#include "base/error.h"
#include "cuda_skip.h"
#include "fixture.h"
#include "teacher/style.h"
#include "test_util.h"

namespace gh::model {
namespace {

// One set of inputs for the whole suite (the teacher renders are the slow part).
class TrainTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    test::WriteTestInputs(dir_->path() / "one", 1, 2, 32);
    test::WriteTestInputs(dir_->path() / "two", 2, 2, 32);
  }
  static void TearDownTestSuite() { delete dir_; }
  static test::TempDir* dir_;
};
test::TempDir* TrainTest::dir_ = nullptr;

TEST_F(TrainTest, TinyRunOverfitsOneSubject) {
  TrainOptions o = test::TinyTrainOptions(dir_->path() / "one", (dir_->path() / "fit").string());
  o.adversarial = false;  // reconstruction only: the loss has to fall steadily
  o.threads = 2;
  o.batch = 2;
  o.total_kimg = 0.16;     // 80 steps
  o.kimg_per_tick = 0.01;  // stats over 5 steps: the first line is the untrained model
  o.snapshot_ticks = 1000;
  o.face_drop_prob = 0.0;
  const TrainSummary s = Train(o);
  const auto stats = test::ReadStats(fs::path(o.out) / "stats.jsonl");
  ASSERT_GE(stats.size(), 5u);
  const double first = stats.front()["G/rgb"], last = stats.back()["G/rgb"];
  EXPECT_LT(last, first / 3.0) << "RGB L1 from " << first << " to " << last;
  const double mask_first = stats.front()["G/mask"], mask_last = stats.back()["G/mask"];
  EXPECT_LT(mask_last, mask_first / 2.0);
  EXPECT_TRUE(fs::exists(s.last_snapshot));
  EXPECT_TRUE(fs::exists(fs::path(o.out) / "reals.png"));
  EXPECT_TRUE(fs::exists(fs::path(o.out) / "training_options.json"));
  // Every loss term and the bookkeeping are in the stats.
  for (const char* key : {"G/rgb", "G/mask", "G/seg", "G/seg_mesh", "G/pos", "G/scale", "G/uv",
                          "kimg", "sec_per_kimg", "peak_rss_mb"}) {
    EXPECT_TRUE(stats.back().contains(key)) << key;
  }
  // Gaussian statistics: scales below the cap, opacities in [0, 1].
  for (const char* part : {"face", "hair"}) {
    const double scale = stats.back()[std::string("gauss/") + part + "_scale_mm"];
    const double opacity = stats.back()[std::string("gauss/") + part + "_opacity"];
    EXPECT_GT(scale, 0.0) << part;
    EXPECT_LE(scale, o.scale_cap_mm) << part;
    EXPECT_GE(opacity, 0.0) << part;
    EXPECT_LE(opacity, 1.0) << part;
  }
  // The snapshot loads into a generator that renders the subject.
  Generator g = LoadGenerator(s.last_snapshot);
  EXPECT_EQ(g->config().texture_res, 16);
}

// Trains `unbroken`'s run again into `out` in two halves (the first half, a snapshot, then resumed
// to the end) and expects the weights of the unbroken run, which has already been trained.
void ExpectResumedRunMatches(const TrainOptions& unbroken, const std::string& out) {
  TrainOptions b = unbroken;
  b.out = out;
  b.total_kimg = unbroken.total_kimg / 2;
  Train(b);
  b.total_kimg = unbroken.total_kimg;
  b.resume = true;
  const TrainSummary sb = Train(b);
  Generator ga = LoadGenerator(FindLatestSnapshot(unbroken.out));
  Generator gb = LoadGenerator(sb.last_snapshot);
  auto pa = ga->named_parameters();
  for (auto& p : gb->named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value(), pa[p.key()])) << p.key();
  }
}

TEST_F(TrainTest, ResumeGivesTheSameStepsAsAnUnbrokenRun) {
  TrainOptions o = test::TinyTrainOptions(dir_->path() / "two", (dir_->path() / "a").string());
  o.total_kimg = 0.012;  // 6 steps of 2, R1 every 2nd step, adversarial on
  o.kimg_per_tick = 0.006;
  o.snapshot_ticks = 1;
  Train(o);
  ExpectResumedRunMatches(o, (dir_->path() / "b").string());  // 3 steps, snapshot, resume to 6
  // A run folder with a run in it is not overwritten by accident.
  TrainOptions again = o;
  EXPECT_THROW(Train(again), InputError);
}

// The hair colour balance's draw is a pure function of the data set and the step, so a resumed
// balanced run takes the steps of an unbroken one, across the balance's end too; the run's log
// says what the balance does and where it ends.
TEST_F(TrainTest, BalancedRunResumesAsAnUnbrokenOne) {
  TrainOptions o = test::TinyTrainOptions(dir_->path() / "two", (dir_->path() / "bal_a").string());
  o.total_kimg = 0.008;  // 4 steps of 2: resumed at step 2, uniform from step 3
  o.kimg_per_tick = 0.004;
  o.snapshot_ticks = 1;
  o.balance_hair_colour = 1.0;
  o.balance_until_kimg = 0.006;
  Train(o);
  std::ifstream log(fs::path(o.out) / "log.txt");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("hair colour balance 1.00"), std::string::npos) << text;
  EXPECT_NE(text.find("uniform from step 3"), std::string::npos) << text;
  ExpectResumedRunMatches(o, (dir_->path() / "bal_b").string());
}

// The learning rates' decay: a pure function of the images seen, so the steps before it are those
// of a run without it; over the last lr_decay_kimg the steps shrink (Adam's step is proportional
// to its learning rate, here falling linearly from 1 to 0, so about half the distance).
TEST_F(TrainTest, LearningRateDecayShrinksOnlyTheLastSteps) {
  TrainOptions o = test::TinyTrainOptions(dir_->path() / "two", (dir_->path() / "lr_mid").string());
  o.adversarial = false;
  o.ema_kimg = 0.0;  // the snapshot's G_ema is G
  o.face_drop_prob = 0.0;
  o.total_kimg = 0.02;  // 10 steps of 2
  o.kimg_per_tick = 0.004;
  o.snapshot_ticks = 100;
  Train(o);
  TrainOptions constant = o;
  constant.out = (dir_->path() / "lr_constant").string();
  constant.total_kimg = 0.04;
  Train(constant);
  TrainOptions decayed = constant;
  decayed.out = (dir_->path() / "lr_decayed").string();
  decayed.lr_decay_kimg = 0.02;  // the last 10 steps
  Train(decayed);
  const auto stats = test::ReadStats(fs::path(decayed.out) / "stats.jsonl");
  ASSERT_EQ(stats.size(), 10u);
  EXPECT_DOUBLE_EQ(stats[4]["lr_factor"].get<double>(), 1.0);       // the tick of steps 8-9
  EXPECT_NEAR(stats.back()["lr_factor"].get<double>(), 0.1, 1e-9);  // step 19: 2 of the 20 images
  // A run of half the length without decay is where both runs stood at the decay's start.
  Generator mid = LoadGenerator(FindLatestSnapshot(o.out));
  Generator a = LoadGenerator(FindLatestSnapshot(constant.out));
  Generator b = LoadGenerator(FindLatestSnapshot(decayed.out));
  auto pm = mid->named_parameters(), pa = a->named_parameters();
  double moved_constant = 0, moved_decayed = 0;
  for (auto& p : b->named_parameters()) {
    moved_constant += (pa[p.key()] - pm[p.key()]).abs().sum().item<double>();
    moved_decayed += (p.value() - pm[p.key()]).abs().sum().item<double>();
  }
  ASSERT_GT(moved_constant, 0.0);
  const double ratio = moved_decayed / moved_constant;
  EXPECT_GT(ratio, 0.3) << "the decayed run stopped learning";
  EXPECT_LT(ratio, 0.75) << "the decay did not reach the optimisers";
}

// SIGTERM (what Slurm sends before it preempts or requeues a job) in the middle of a run: the
// run stops after the step it is in, saves a snapshot of that step and throws StoppedError; the
// resumed run ends with the parameters of an unbroken one (one thread: bit for bit).
TEST_F(TrainTest, SigtermSnapshotsTheCurrentStepAndResumeMatchesAnUnbrokenRun) {
  TrainOptions o = test::TinyTrainOptions(dir_->path() / "two", (dir_->path() / "u").string());
  o.total_kimg = 0.08;  // 40 steps of 2, ticks every 4 steps, snapshots only at the end
  o.kimg_per_tick = 0.008;
  o.snapshot_ticks = 100;
  Train(o);
  TrainOptions b = o;
  b.out = (dir_->path() / "s").string();
  std::string stopped;
  std::thread run([&] {
    try {
      Train(b);
    } catch (const StoppedError& e) {
      stopped = e.what();
    }
  });
  // Once the first tick is written the handlers are in place and steps are running.
  const fs::path stats = fs::path(b.out) / "stats.jsonl";
  for (int i = 0; i < 3000 && !(fs::exists(stats) && fs::file_size(stats) > 0); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(stats));
  ::kill(::getpid(), SIGTERM);
  run.join();
  ASSERT_NE(stopped.find("SIGTERM at step"), std::string::npos) << stopped;
  const std::string snapshot = FindLatestSnapshot(b.out);
  ASSERT_FALSE(snapshot.empty());
  const int stop_step = std::stoi(stopped.substr(stopped.find("at step ") + 8));
  EXPECT_GT(stop_step, 0);
  EXPECT_LT(stop_step, 40) << stopped;
  b.resume = true;
  const TrainSummary sb = Train(b);
  EXPECT_EQ(sb.steps, 40);
  Generator ga = LoadGenerator(FindLatestSnapshot(o.out));
  Generator gb = LoadGenerator(sb.last_snapshot);
  auto pa = ga->named_parameters();
  for (auto& p : gb->named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value(), pa[p.key()])) << p.key();
  }
}

TEST_F(TrainTest, BadInputsAreRefused) {
  const fs::path root = dir_->path() / "two";
  TrainOptions o = test::TinyTrainOptions(root, (dir_->path() / "bad").string());
  o.total_kimg = 0.002;
  {
    TrainOptions m = o;
    m.data = (dir_->path() / "missing").string();
    EXPECT_THROW(Train(m), InputError);
  }
  {
    // A PCA whose topology differs from the hair template.
    const fs::path other = dir_->path() / "other_pca";
    geom::WriteHairPca(other.string(), test::TestHairPca(test::Ellipsoid(
                                           {0, 0, 0}, {0.2, 0.3, 0.25}, 20, 10, 0.7)));
    TrainOptions m = o;
    m.pca = other.string();
    EXPECT_THROW(Train(m), InputError);
  }
  {
    // Templates folder without its manifest.
    const fs::path t = dir_->path() / "templates_nomanifest";
    fs::create_directories(t);
    fs::copy(root / "templates" / "face.obj", t / "face.obj");
    fs::copy(root / "templates" / "hair.obj", t / "hair.obj");
    TrainOptions m = o;
    m.templates = t.string();
    EXPECT_THROW(Train(m), InputError);
  }
  {
    // A dataset whose images are corrupt: the first batch that reads one stops the run with an
    // InputError naming the file (raised on a loader thread, rethrown in the training loop).
    const fs::path d = dir_->path() / "corrupt";
    fs::copy(root / "data", d, fs::copy_options::recursive);
    for (const auto& f : fs::directory_iterator(d / "images"))
      std::ofstream(f.path()) << "not a png";
    TrainOptions m = o;
    m.data = d.string();
    m.out = (dir_->path() / "bad_corrupt").string();
    // Found by the up-front header check, before the run folder exists.
    try {
      Train(m);
      ADD_FAILURE() << "a data set of corrupt images was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(e.path().find((d / "images").string()), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(m.out));
  }
}

TEST(TrainOptionsCheck, NamesTheBadField) {
  TrainOptions o;
  o.data = "d";
  o.templates = "t";
  o.pca = "p";
  o.out = "o";
  EXPECT_NO_THROW(o.Check());
  // Each bad value alone makes Check() name its field.
  auto expect_field = [&o](const std::string& field,
                           const std::function<void(TrainOptions&)>& bad) {
    TrainOptions b = o;
    bad(b);
    try {
      b.Check();
      ADD_FAILURE() << "accepted bad " << field;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), field);
    }
  };
  expect_field("texture_res", [](TrainOptions& b) { b.texture_res = 48; });
  expect_field("batch", [](TrainOptions& b) { b.batch = 0; });
  expect_field("device", [](TrainOptions& b) { b.device = "tpu"; });
  expect_field("attention_tokens", [](TrainOptions& b) { b.attention_tokens = 7; });
  expect_field("data", [](TrainOptions& b) { b.data = ""; });
  expect_field("lr_decay_kimg", [](TrainOptions& b) { b.lr_decay_kimg = -1.0; });
  expect_field("lr_decay_kimg", [](TrainOptions& b) { b.lr_decay_kimg = b.total_kimg * 2; });
  TrainOptions b = o;
  b.device = "cuda";
  b.data = "d";
  if (test::CudaSkipReason().empty()) {
    EXPECT_THROW(Train(b), InputError);  // cuda accepted; the dataset 'd' is missing
  } else {
    EXPECT_THROW(Train(b), OptionError);  // no CUDA kernels or device: says so
  }
  b.device = "gpu";
  EXPECT_THROW(Train(b), OptionError);
  b.device = "cuda:x";
  EXPECT_THROW(Train(b), OptionError);
}

// A profile as shipped in configs/train/.
Json ShippedProfile(const char* name) {
  return ReadJson(std::string(GH_SOURCE_DIR) + "/configs/train/" + name + ".json");
}

TEST(TrainProfiles, ShippedProfilesParseAndCheck) {
  for (const char* name : {"quick", "cpu", "paper"}) {
    TrainOptions o = ShippedProfile(name).get<TrainOptions>();
    o.data = "d";
    o.templates = "t";
    o.pca = "p";
    o.out = "o";
    EXPECT_NO_THROW(o.Check()) << name;
    EXPECT_EQ(o.profile, name);
  }
  EXPECT_THROW(FindTrainProfile("no-such-profile"), OptionError);
}

// The quick and cpu profiles train on the procedural teacher: their student reads the latent
// dimensions the teacher's style reads, no fewer (it could not learn them) and no more (noise),
// and their length as well (see TeacherStyle.ReadsTheLengthOfTheLatent*).
TEST(TrainProfiles, QuickAndCpuReadTheTeachersStyleDims) {
  for (const char* name : {"quick", "cpu"}) {
    const Json j = ShippedProfile(name);
    EXPECT_EQ(j.at("z_dim").get<int>(), teacher::kStyleLatentDims) << name;
    EXPECT_FALSE(j.at("mapping_normalize_z").get<bool>()) << name;
  }
}

// The mean-colour term is a deviation of the profiles that train on the procedural teacher (issue
// 21); the paper profile keeps the paper's objective.
TEST(TrainProfiles, OnlyTheTeacherProfilesWeighTheRegionColour) {
  auto weight = [](const char* name) {
    return ShippedProfile(name).get<TrainOptions>().lambda_region_colour;
  };
  EXPECT_GT(weight("quick"), 0.0);
  EXPECT_GT(weight("cpu"), 0.0);
  EXPECT_EQ(weight("paper"), 0.0);
}

// The learning-rate decay is a deviation of the teacher profiles (issue 21): the paper profile
// keeps StyleGAN's constant learning rates, and a decay ends with the run.
TEST(TrainProfiles, OnlyTheTeacherProfilesDecayTheLearningRates) {
  for (const char* name : {"quick", "cpu"}) {
    const TrainOptions o = ShippedProfile(name).get<TrainOptions>();
    EXPECT_GT(o.lr_decay_kimg, 0.0) << name;
    EXPECT_LE(o.lr_decay_kimg, o.total_kimg) << name;
  }
  EXPECT_EQ(ShippedProfile("paper").get<TrainOptions>().lr_decay_kimg, 0.0);
}

// The balance's end: the first step whose images begin at or after balance_until_kimg.
TEST(TrainSchedule, BalanceEndsAtTheFirstStepPastItsKimg) {
  TrainOptions o;
  o.batch = 4;
  o.balance_hair_colour = 0.5;
  EXPECT_EQ(BalanceEndStep(o), -1);  // the whole run
  o.balance_until_kimg = 18;
  EXPECT_EQ(BalanceEndStep(o), 4500);
  o.balance_until_kimg = 0.0061;
  EXPECT_EQ(BalanceEndStep(o), 2);
  o.balance_until_kimg = 0;
  EXPECT_EQ(BalanceEndStep(o), 0);  // never balanced
  o.balance_hair_colour = 0;
  o.balance_until_kimg = 18;
  EXPECT_EQ(BalanceEndStep(o), -1);  // no balance to end
}

// Only cpu balances the hair colours, and ends the balance before the run's end: measured a gain
// at cpu size and a trade at quick size (configs/train/cpu.json).
TEST(TrainProfiles, OnlyCpuBalancesTheHairColours) {
  EXPECT_DOUBLE_EQ(ShippedProfile("cpu").get<TrainOptions>().balance_hair_colour, 0.5);
  EXPECT_DOUBLE_EQ(ShippedProfile("cpu").get<TrainOptions>().balance_until_kimg, 18.0);
  for (const char* name : {"quick", "paper"}) {
    EXPECT_DOUBLE_EQ(ShippedProfile(name).get<TrainOptions>().balance_hair_colour, 0.0) << name;
  }
}

// The teacher profiles weigh the adversarial term at a tenth of the paper's (issue 21: at 1 the
// camera-conditioned discriminator pulls the colours away from the seed's); the paper keeps 1.
TEST(TrainProfiles, OnlyTheTeacherProfilesWeakenTheAdversarialTerm) {
  for (const char* name : {"quick", "cpu"}) {
    EXPECT_DOUBLE_EQ(ShippedProfile(name).get<TrainOptions>().lambda_adv, 0.1) << name;
  }
  EXPECT_DOUBLE_EQ(ShippedProfile("paper").get<TrainOptions>().lambda_adv, 1.0);
}

// Every architecture option reaches the generator's config, under its own name (g_channel_base
// and g_channel_max as channel_base and channel_max); the config's other fields keep defaults.
TEST(GeneratorConfigFromOptions, TakesTheArchitectureOptionsAndNothingElse) {
  TrainOptions o;
  int n = 0;
  o.VisitOptions([&](auto& field, const OptionInfo&) {
    using Field = std::decay_t<decltype(field)>;
    ++n;
    if constexpr (std::is_same_v<Field, bool>) {
      field = !field;
    } else if constexpr (std::is_arithmetic_v<Field>) {
      field = static_cast<Field>(field + n + 0.25);
    }
  });
  const Json config = GeneratorConfigFromOptions(o);
  const Json options = o;
  const Json defaults = GeneratorConfig();
  int from_options = 0;
  for (const auto& [key, value] : config.items()) {
    const std::string option = key == "channel_base" || key == "channel_max" ? "g_" + key : key;
    if (options.contains(option)) {
      EXPECT_EQ(value, options.at(option)) << key;
      EXPECT_NE(value, defaults.at(key)) << key;
      ++from_options;
    } else {
      EXPECT_EQ(value, defaults.at(key)) << key;
    }
  }
  EXPECT_EQ(from_options, 17);
}

// Snapshots written before mapping_normalize_z existed were trained with StyleGAN's normalisation.
TEST(GeneratorConfigFromOptions, OlderSnapshotsKeepNormalisingZ) {
  Json stored = GeneratorConfig();
  stored.erase("mapping_normalize_z");
  EXPECT_TRUE(stored.get<GeneratorConfig>().mapping_normalize_z);
  GeneratorConfig off;
  off.mapping_normalize_z = false;
  EXPECT_FALSE(Json(off).get<GeneratorConfig>().mapping_normalize_z);
}

}  // namespace
}  // namespace gh::model
