#pragma once
// fit-hair: deforms the hair template to one subject's multi-view hair segmentation (paper 3.1.2).
// Per-face Jacobians J and a translation t give the vertices through the Poisson solve; the hair
// label rendered with the subject's head as occluder is compared with the captured hair mask by L1
// in every view; J is pulled toward identity (and its normal part, which the images cannot see).
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/image.h"
#include "base/mesh.h"

namespace gh {

struct FitHairOptions {
  std::string capture;  // subject folder: manifest.json, cameras.krt, seg/<camera>.png, head.obj
  std::string template_mesh;      // hair template mesh (.obj/.ply), flag --template
  std::string out;                // fitted mesh (.ply or .obj); report and overlay go beside it
  int iterations = 500;           // Adam steps
  int render_size = 192;          // pixels, longest side of the images the loss compares
  int max_views = 0;              // cameras used (evenly spread over the capture), 0 = all
  double lr_jacobian = 0.01;      // Adam learning rate on J (dimensionless)
  double lr_translation = 0.002;  // Adam learning rate on t (world units)
  double identity_weight = 0.05;  // weight of mean((J - I)^2)
  double normal_weight = 1.0;     // weight of mean(|(J - I) n|^2), the part images cannot see
  // Flip barrier on the solved mesh: r = deformed face area projected on the template normal /
  // template area (r <= 0 is a flipped face); weight of mean(max(0, flip_margin - r)^2). It acts
  // on the realised mesh because that is where flips are counted (the Poisson solve matches J only
  // in least squares); it is zero for healthy faces, so IoU is not traded away, and the small
  // margin still lets faces shrink where the template is longer than the hair (short styles).
  double flip_weight = 10.0;
  double flip_margin = 0.1;    // area ratio below which the barrier acts (dimensionless)
  double smooth_weight = 0.0;  // weight of mean |J_a - J_b|^2 over edge-sharing faces (off)
  int threads = 1;             // OpenMP threads for rendering (1 = one core per subject)
  // torch device of the label rendering: cpu, cuda or cuda:N (CUDA builds); the Poisson solve
  // stays on the CPU (one sparse factor; vertices and their gradient cross once per iteration).
  std::string device = "cpu";
  int overlay_views = 4;  // views in the overlay PNG
  int log_every = 50;     // iterations between progress lines and loss-curve samples

  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(FitHairOptions, capture, template_mesh, out,
                                                iterations, render_size, max_views, lr_jacobian,
                                                lr_translation, identity_weight, normal_weight,
                                                flip_weight, flip_margin, smooth_weight, threads,
                                                device, overlay_views, log_every)

// One subject's studio capture (conventions.md "Studio capture").
struct Capture {
  std::string dir;
  int width = 0, height = 0;
  std::vector<std::string> camera_names;
  std::vector<Camera> cameras;
  std::vector<LabelImage> segs;  // 0 background, 1 face, 2 hair
  TriMesh head;                  // empty when the capture has no head.obj
  bool has_head = false;
};
// Throws InputError naming the file on anything missing, unreadable or inconsistent.
Capture ReadCapture(const std::string& dir);

struct FitHairResult {
  TriMesh fitted;
  std::vector<double> iou_before, iou_after;  // per view, at capture resolution
  double mean_iou_before = 0.0, mean_iou_after = 0.0;
  int flipped_faces = 0;
  std::vector<double> loss_curve;  // data term (L1) at every iteration
  double seconds = 0.0;
};

// Fits and writes FIT mesh, <stem>.fit.json (report), <stem>.overlay.png and a run record.
FitHairResult RunFitHair(const FitHairOptions& options);

// Hair IoU of `hair` rendered (with `head` as occluder when non-empty) against seg == 2.
double HairIou(const TriMesh& hair, const TriMesh* head, const Camera& camera,
               const LabelImage& seg);
// Faces whose normal turned against the template's.
int CountFlippedFaces(const TriMesh& tmpl, const Eigen::MatrixX3d& deformed);

}  // namespace gh
