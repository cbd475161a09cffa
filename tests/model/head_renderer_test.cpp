// The segmentation of a student's render (render's contact sheets and the fidelity metric's mIoU).
#include "model/head_renderer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "base/error.h"

namespace gh {
namespace {

// One row of four pixels: weights (background, face, hair) as the splatting gives them (they sum
// to one) and alpha = face + hair.
torch::Tensor Weights() {
  const float w[3][4] = {{0.70f, 0.42f, 0.10f, 0.10f},   // background: 1 - alpha
                         {0.20f, 0.23f, 0.60f, 0.10f},   // face
                         {0.10f, 0.35f, 0.30f, 0.80f}};  // hair
  return torch::from_blob(const_cast<float*>(&w[0][0]), {3, 1, 4}, torch::kFloat32).clone();
}

TEST(SegFromWeights, CoveredPixelsTakeTheLargerOfFaceAndHair) {
  const torch::Tensor weights = Weights();
  const torch::Tensor alpha = weights.index({torch::indexing::Slice(1, 3)}).sum(0);
  const LabelImage seg = model::SegFromWeights(weights, alpha);
  ASSERT_EQ(seg.width, 4);
  ASSERT_EQ(seg.height, 1);
  EXPECT_EQ(seg.at(0, 0), 0);  // alpha 0.3: background
  // alpha 0.58: the background's 0.42 outweighs face and hair, and hair (0.35) outweighs face
  // (0.23). The teacher labels such a pixel hair; an argmax over all three called it face.
  EXPECT_EQ(seg.at(0, 1), 2);
  EXPECT_EQ(seg.at(0, 2), 1);
  EXPECT_EQ(seg.at(0, 3), 2);
}

TEST(SegFromWeights, ShapesMustAgree) {
  EXPECT_THROW(model::SegFromWeights(torch::zeros({2, 1, 4}), torch::zeros({1, 4})), Error);
  EXPECT_THROW(model::SegFromWeights(torch::zeros({3, 1, 4}), torch::zeros({4, 1})), Error);
}

}  // namespace
}  // namespace gh
