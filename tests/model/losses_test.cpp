// The mean-colour term of the teacher's face and hair regions (lambda_region_colour, issue 21).
#include "model/losses.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/train.h"

namespace gh::model {
namespace {

// Two 6 x 4 images: rows 0-1 face (label 1), rows 2-3 hair (label 2), rows 4-5 background.
torch::Tensor BandLabels() {
  auto labels = torch::zeros({2, 6, 4}, torch::kLong);
  labels.slice(1, 0, 2).fill_(1);
  labels.slice(1, 2, 4).fill_(2);
  return labels;
}

TEST(RegionMeanColour, IsTheSquaredDistanceOfEachRegionsMeanColour) {
  const auto labels = BandLabels();
  auto teacher = torch::zeros({2, 3, 6, 4});
  auto student = torch::zeros({2, 3, 6, 4});
  // Image 0: hair 0.1 grey drawn as 0.5 grey (distance^2 3 * 0.16), face right.
  teacher[0].slice(1, 2, 4).fill_(0.1);
  student[0].slice(1, 2, 4).fill_(0.5);
  // Image 1: the face's red channel off by 0.2 (0.04), hair right.
  teacher[1][0].slice(0, 0, 2).fill_(0.6);
  student[1][0].slice(0, 0, 2).fill_(0.4);
  // Mean over the two images of each region, then over the regions.
  const double expected = 0.5 * ((0.0 + 0.04) / 2 + (3 * 0.16 + 0.0) / 2);
  EXPECT_NEAR(RegionMeanColourError(student, teacher, labels, 1).item<double>(), expected, 1e-6);
}

// A term of the mean colour, not of the pixels: noise that keeps each region's mean costs nothing
// (its L1 does not), the background does not count, and a region under min_pixels is left out.
TEST(RegionMeanColour, SeesOnlyTheMeansOfTheTeachersRegions) {
  const auto labels = BandLabels();
  const auto teacher = torch::full({2, 3, 6, 4}, 0.5);
  // +-0.3 in alternate columns: every row holds both signs equally.
  const auto sign = (torch::arange(4) % 2 * 2 - 1).to(torch::kFloat).view({1, 1, 1, 4});
  auto student = teacher + 0.3 * sign;
  EXPECT_NEAR(RegionMeanColourError(student, teacher, labels, 1).item<double>(), 0.0, 1e-7);
  EXPECT_GT((student - teacher).abs().mean().item<double>(), 0.29);
  // The background rows far off: no cost.
  student.slice(2, 4, 6).fill_(1.0);
  EXPECT_NEAR(RegionMeanColourError(student, teacher, labels, 1).item<double>(), 0.0, 1e-7);
  // The hair (8 pixels) all off by 0.2: counted at min_pixels 8, left out at 9.
  student.slice(2, 2, 4).fill_(0.7);
  EXPECT_NEAR(RegionMeanColourError(student, teacher, labels, 8).item<double>(), 0.5 * 3 * 0.04,
              1e-6);
  EXPECT_NEAR(RegionMeanColourError(student, teacher, labels, 9).item<double>(), 0.0, 1e-7);
}

// Its gradient is the mean's: every pixel of a region gets the same pull, in proportion to the
// region's colour error (checked against finite differences of the term).
TEST(RegionMeanColour, GradientMatchesFiniteDifferences) {
  torch::manual_seed(3);
  const auto labels = torch::randint(0, 3, {2, 6, 6}, torch::kLong);
  const auto teacher = torch::rand({2, 3, 6, 6}, torch::kDouble);
  auto student = torch::rand({2, 3, 6, 6}, torch::kDouble).requires_grad_(true);
  RegionMeanColourError(student, teacher, labels, 2).backward();
  const auto grad = student.grad().clone();
  const double h = 1e-6;
  for (int64_t i : {0, 17, 40, 101, 150, 200}) {
    auto plus = student.detach().clone(), minus = student.detach().clone();
    plus.view(-1)[i] += h;
    minus.view(-1)[i] -= h;
    const double fd = (RegionMeanColourError(plus, teacher, labels, 2).item<double>() -
                       RegionMeanColourError(minus, teacher, labels, 2).item<double>()) /
                      (2 * h);
    EXPECT_NEAR(grad.view(-1)[i].item<double>(), fd, 1e-7) << "element " << i;
  }
}

TEST(RegionMeanColour, IsWeightedByItsOptionAndOffByDefault) {
  TrainOptions o;
  EXPECT_EQ(o.lambda_region_colour, 0.0) << "the paper has no such term";
  o.lambda_region_colour = 20.0;
  EXPECT_EQ(GeneratorTermWeights(o).at("region_colour"), 20.0);
  o.lambda_region_colour = -1.0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace gh::model
