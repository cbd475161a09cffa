#pragma once
// Fidelity to the teacher on held-out subjects: the one protocol of `render --metrics fidelity`
// and of the trainer's metric-fidelity.jsonl at each snapshot. Each held-out subject (a seed, z =
// RandomState(seed)) is drawn as render and swap draw heads: the mapping conditioned on the frontal
// camera, psi 1, CFG omega 1, constant noise. It is rendered from `cameras` cameras of the
// 360-degree pose sampler (one fixed-seed draw, in subject order) and compared with the procedural
// teacher's render of the same z and camera.
#include <nlohmann/json.hpp>
#include <vector>

#include "base/camera.h"
#include "base/image.h"
#include "model/head_renderer.h"
#include "teacher/teacher.h"

namespace gh::eval {

// Sums over held-out views of how a student's renders match the teacher's.
class FidelityAccumulator {
 public:
  // One view: the student's render, the label render of the meshes under its Gaussians (face
  // template 1, hair mesh 2; empty for none) and the teacher's render of the same z and camera.
  // Returns the view's own figures: psnr, ssim, mask_iou, seg_miou_face_hair, and per region
  // ("face", "hair") the teacher's and the student's mean RGB and their distance (null where
  // either has too few pixels of it), and the hair's share of the image in each.
  nlohmann::json Add(const model::HeadView& student, const LabelImage& mesh_labels,
                     const teacher::TeacherRender& teacher);
  // What a baseline drew at that view (e.g. the mean teacher image of other subjects there).
  void AddBaseline(const teacher::TeacherRender& baseline, const teacher::TeacherRender& teacher);
  // The student's view again with another subject's w_hair (w_face kept): the mean |RGB change|
  // inside the hair (of either render) and inside the face (of both renders).
  void AddSwap(const model::HeadView& student, const model::HeadView& swapped);

  int Views() const { return views_; }
  // PSNR, SSIM, mask IoU, face/hair mIoU, where the error is, region colours, silhouette errors;
  // the baseline's PSNR / mask IoU / mIoU and the swap changes when those were added.
  nlohmann::json Results() const;

 private:
  int views_ = 0;
  double psnr_ = 0, ssim_ = 0, iou_ = 0, miou_ = 0;
  double region_se_[3] = {0, 0, 0};  // squared RGB error per teacher label
  long region_px_[3] = {0, 0, 0};
  double spill_ = 0, spill_hair_ = 0, miss_ = 0, shift_x_ = 0, shift_y_ = 0;
  double mesh_spill_ = 0, mesh_spill_hair_ = 0;
  int mesh_views_ = 0;
  // Per view, the mean colour of the face and hair regions and the hair's share of the image.
  std::vector<std::vector<double>> colour_teacher_[3], colour_student_[3];
  std::vector<double> hair_area_teacher_, hair_area_student_;
  int baseline_views_ = 0;
  double base_psnr_ = 0, base_iou_ = 0, base_miou_ = 0;
  double swap_hair_sum_ = 0, swap_hair_px_ = 0, swap_face_sum_ = 0, swap_face_px_ = 0;
  int swap_views_ = 0;
};

// The held-out views.
struct FidelitySet {
  std::vector<uint32_t> seeds;  // held-out subjects
  int cameras = 4;              // views per subject
  int resolution = 128;         // pixels per side
  int baseline_subjects = 0;    // teacher subjects averaged per view for the baseline (0 = none)
};

// The teacher's renders of a FidelitySet, made once, and the protocol's student renders.
class FidelityEvaluation {
 public:
  explicit FidelityEvaluation(const FidelitySet& set);
  // FidelityAccumulator's results over every view, with the swap changes when there are two
  // subjects or more; `grid` (if given) gets teacher | student | 2 |error| of the first view of
  // each of the first 8 subjects; `per_view` (if given) each view's figures (Add's), with its seed,
  // camera index and pose, in subject and camera order.
  nlohmann::json Evaluate(model::HeadRenderer& renderer, std::vector<Image>* grid = nullptr,
                          std::vector<nlohmann::json>* per_view = nullptr) const;
  int Views() const { return static_cast<int>(set_.seeds.size()) * set_.cameras; }

 private:
  // The orbit cameras of a subject's drawn poses.
  std::vector<Camera> CamerasOf(size_t subject) const;

  FidelitySet set_;
  std::vector<std::vector<Pose>> poses_;                       // per subject and camera
  std::vector<std::vector<teacher::TeacherRender>> teacher_;   // per subject and camera
  std::vector<std::vector<teacher::TeacherRender>> baseline_;  // likewise (empty without baseline)
};

}  // namespace gh::eval
