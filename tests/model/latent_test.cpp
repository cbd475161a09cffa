// What the latent decides reaches the picture: a short training run on many subjects (one view
// each) makes the student's skin brighter where the teacher's is, seed by seed (issue 21: the
// student drew one face for every seed). End to end through train: the loader's pairing of latent,
// image and camera, the mapping, the synthesis, the EMA generator of the snapshot.
#include <gtest/gtest.h>

#include "fixture.h"
#include "io/dataset.h"
#include "model/data.h"
#include "model/train.h"
#include "test_util.h"

namespace gh::model {
namespace {

// Pearson correlation of two [N] tensors.
double Correlation(const torch::Tensor& a, const torch::Tensor& b) {
  auto x = a.to(torch::kDouble) - a.to(torch::kDouble).mean();
  auto y = b.to(torch::kDouble) - b.to(torch::kDouble).mean();
  return ((x * y).sum() / (x.norm() * y.norm() + 1e-12)).item<double>();
}

double Luma(const std::vector<double>& rgb) {
  return 0.2126 * rgb.at(0) + 0.7152 * rgb.at(1) + 0.0722 * rgb.at(2);
}

// Correlation over the data set's subjects between the luma of the teacher's skin colour (its
// style in the manifest) and that of the mean colour of G_face's Gaussians for the subject's latent
// and camera: camera-independent, so only what the latent decides can correlate.
double SkinLumaCorrelation(Generator& g, const io::Dataset& data) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> z, labels;
  std::vector<float> teacher;
  for (int e = 0; e < static_cast<int>(data.entries.size()); ++e) {
    z.push_back(EntryLatent(data, e));
    labels.push_back(EntryLabel(data, e));
    for (const Json& subject : data.manifest.at("subjects")) {
      if (subject.at("seed").get<uint32_t>() == data.entries[e].seed)
        teacher.push_back(Luma(subject.at("style").at("skin_rgb").get<std::vector<double>>()));
    }
  }
  SynthesisControl control;
  control.noise_mode = NoiseMode::kConst;
  auto gen = g->forward(torch::stack(z), torch::stack(labels), 1.0, control);
  auto weights = torch::tensor({0.2126f, 0.7152f, 0.0722f});
  auto student = (gen.face.rgb.mean(1) * weights).sum(1);
  return Correlation(student, torch::tensor(teacher));
}

TEST(GeneratorLatent, ShortRunLearnsEachSeedsSkinTone) {
  test::TempDir dir;
  test::WriteTestInputs(dir.path(), 32, 1, 32);
  TrainOptions o = test::TinyTrainOptions(dir.path(), (dir.path() / "run").string());
  o.adversarial = false;
  // The quick profile's optimisation (configs/train/quick.json).
  o.batch = 8;
  o.g_lr = 0.01;
  o.mapping_lr_mult = 3.0;
  o.lambda_seg_mesh = 10.0;
  o.total_kimg = 1.2;  // 150 steps: ~37 passes over the 32 subjects
  o.kimg_per_tick = 0.4;
  o.snapshot_ticks = 1000;
  const io::Dataset data = io::ReadDataset(o.data);
  // The untrained generator's skin does not follow the teacher's.
  torch::manual_seed(static_cast<uint64_t>(o.seed));
  Generator untrained(GeneratorConfigFromOptions(o),
                      LoadGeneratorAssets(o.templates, o.pca, o.texture_res));
  const double before = SkinLumaCorrelation(untrained, data);
  const TrainSummary s = Train(o);
  Generator trained = LoadGenerator(s.last_snapshot);
  const double after = SkinLumaCorrelation(trained, data);
  RecordProperty("skin_luma_corr_before", std::to_string(before));
  RecordProperty("skin_luma_corr_after", std::to_string(after));
  // One threshold: chance for 32 subjects is |r| ~ 0.18; the untrained generator stays below it,
  // 150 steps of the quick profile's optimisation reach 0.68.
  constexpr double kLearnt = 0.55;
  EXPECT_LT(std::abs(before), kLearnt) << "untrained skin luma correlation " << before;
  EXPECT_GT(after, kLearnt) << "skin luma correlation " << before << " -> " << after;
}

}  // namespace
}  // namespace gh::model
