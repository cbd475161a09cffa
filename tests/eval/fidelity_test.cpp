// The fidelity metric's accumulator on hand-made views whose figures are known.
#include "eval/fidelity.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gh {
namespace {

constexpr int kSize = 16;  // pixels per side (SSIM's 11-tap window needs more than 11)

// A view: face (label 1, grey) in the left half of rows 4..11, hair (label 2, brown) in the right
// half of those rows, white background elsewhere.
teacher::TeacherRender MakeTeacher() {
  teacher::TeacherRender t{Image(kSize, kSize, 3, 1.0f), LabelImage(kSize, kSize),
                           LabelImage(kSize, kSize)};
  for (int y = 4; y < 12; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const bool hair = x >= kSize / 2;
      t.seg.at(y, x) = hair ? 2 : 1;
      t.mask.at(y, x) = 255;
      const float rgb[3] = {hair ? 0.4f : 0.6f, hair ? 0.25f : 0.6f, hair ? 0.1f : 0.6f};
      for (int c = 0; c < 3; ++c) t.rgb.at(y, x, c) = rgb[c];
    }
  }
  return t;
}

model::HeadView AsStudent(const teacher::TeacherRender& t) {
  model::HeadView v;
  v.rgb = t.rgb;
  v.seg = t.seg;
  return v;
}

TEST(FidelityAccumulator, AStudentDrawingTheTeacherScoresPerfectly) {
  const teacher::TeacherRender t = MakeTeacher();
  eval::FidelityAccumulator acc;
  acc.Add(AsStudent(t), t.seg, t);
  acc.Add(AsStudent(t), LabelImage(), t);  // no mesh labels for this view
  EXPECT_EQ(acc.Views(), 2);
  const nlohmann::json r = acc.Results();
  EXPECT_TRUE(std::isinf(r.at("psnr").get<double>()));
  EXPECT_DOUBLE_EQ(r.at("ssim").get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r.at("mask_iou").get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r.at("seg_miou_face_hair").get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(r.at("mask_spill_share").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(r.at("mask_miss_share").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(r.at("mesh_spill_share").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(r.at("pixel_share_hair").get<double>(), 64.0 / 256.0);
  EXPECT_DOUBLE_EQ(r.at("hair_colour_error").get<double>(), 0.0);
  // Neither baseline nor swap was added: their figures are absent.
  EXPECT_FALSE(r.contains("psnr_baseline"));
  EXPECT_FALSE(r.contains("swap_hair_change"));
}

TEST(FidelityAccumulator, EachViewsOwnFiguresAreReturned) {
  const teacher::TeacherRender t = MakeTeacher();
  model::HeadView v = AsStudent(t);
  // The student draws the hair 0.1 darker in each channel and no face at all.
  for (int y = 4; y < 12; ++y) {
    for (int x = 0; x < kSize; ++x) {
      if (x < kSize / 2) v.seg.at(y, x) = 0;
      for (int c = 0; c < 3; ++c)
        v.rgb.at(y, x, c) = x < kSize / 2 ? 1.0f : t.rgb.at(y, x, c) - 0.1f;
    }
  }
  eval::FidelityAccumulator acc;
  const nlohmann::json view = acc.Add(v, LabelImage(), t);
  EXPECT_TRUE(view.at("face").is_null());  // the student has no face pixels to average
  const nlohmann::json& hair = view.at("hair");
  EXPECT_NEAR(hair.at("colour_error").get<double>(), std::sqrt(3.0) * 0.1, 1e-6);
  EXPECT_NEAR(hair.at("teacher_rgb")[1].get<double>(), 0.25, 1e-6);
  EXPECT_NEAR(hair.at("student_rgb")[1].get<double>(), 0.15, 1e-6);
  EXPECT_DOUBLE_EQ(view.at("hair_area_teacher").get<double>(), 64.0 / 256.0);
  EXPECT_DOUBLE_EQ(view.at("hair_area_student").get<double>(), 64.0 / 256.0);
  EXPECT_DOUBLE_EQ(view.at("mask_iou").get<double>(), 0.5);
  // One view: the accumulator's figures are this view's.
  const nlohmann::json r = acc.Results();
  EXPECT_DOUBLE_EQ(r.at("psnr").get<double>(), view.at("psnr").get<double>());
  EXPECT_DOUBLE_EQ(r.at("ssim").get<double>(), view.at("ssim").get<double>());
  EXPECT_DOUBLE_EQ(r.at("seg_miou_face_hair").get<double>(),
                   view.at("seg_miou_face_hair").get<double>());
  EXPECT_DOUBLE_EQ(r.at("hair_colour_error").get<double>(), hair.at("colour_error").get<double>());
  EXPECT_FALSE(r.contains("face_colour_error"));
}

TEST(FidelityAccumulator, ErrorsLandInTheirRegionsAndTheBaselineIsScoredAlike) {
  const teacher::TeacherRender t = MakeTeacher();
  model::HeadView v = AsStudent(t);
  // The student draws one more row of hair below the teacher's (spill), coloured like the hair.
  for (int x = kSize / 2; x < kSize; ++x) {
    v.seg.at(12, x) = 2;
    for (int c = 0; c < 3; ++c) v.rgb.at(12, x, c) = t.rgb.at(11, x, c);
  }
  eval::FidelityAccumulator acc;
  acc.Add(v, LabelImage(), t);
  // A baseline that draws nothing: white, empty mask and labels.
  const teacher::TeacherRender empty{Image(kSize, kSize, 3, 1.0f), LabelImage(kSize, kSize),
                                     LabelImage(kSize, kSize)};
  acc.AddBaseline(empty, t);
  const nlohmann::json r = acc.Results();
  EXPECT_DOUBLE_EQ(r.at("mask_iou").get<double>(), 128.0 / 136.0);
  EXPECT_DOUBLE_EQ(r.at("mask_spill_share").get<double>(), 8.0 / 256.0);
  EXPECT_DOUBLE_EQ(r.at("mask_spill_hair_share").get<double>(), 8.0 / 256.0);
  EXPECT_DOUBLE_EQ(r.at("error_share_background").get<double>(), 1.0);  // all error is the spill
  EXPECT_FALSE(r.contains("mesh_spill_share"));
  EXPECT_DOUBLE_EQ(r.at("mask_iou_baseline").get<double>(), 0.0);
  // Neither class in the baseline: each present class scores IoU 0.
  EXPECT_DOUBLE_EQ(r.at("seg_miou_face_hair_baseline").get<double>(), 0.0);
  EXPECT_LT(r.at("psnr_baseline").get<double>(), r.at("psnr").get<double>());
}

TEST(FidelityAccumulator, ASwapThatRecoloursTheHairChangesTheHairOnly) {
  const teacher::TeacherRender t = MakeTeacher();
  const model::HeadView v = AsStudent(t);
  model::HeadView swapped = v;
  for (int y = 4; y < 12; ++y) {
    for (int x = kSize / 2; x < kSize; ++x) {
      for (int c = 0; c < 3; ++c) swapped.rgb.at(y, x, c) = 0.1f;
    }
  }
  eval::FidelityAccumulator acc;
  acc.Add(v, LabelImage(), t);
  acc.AddSwap(v, swapped);
  const nlohmann::json r = acc.Results();
  // Hair pixels changed by |0.4-0.1|, |0.25-0.1|, |0.1-0.1| on average over the channels.
  EXPECT_NEAR(r.at("swap_hair_change").get<double>(), (0.3 + 0.15 + 0.0) / 3.0, 1e-6);
  EXPECT_DOUBLE_EQ(r.at("swap_face_change").get<double>(), 0.0);
}

}  // namespace
}  // namespace gh
