#pragma once
// Hair fitting (paper 3.1.2): deforms the hair template to one subject's multi-view hair
// segmentation. Per-face Jacobians J and a translation t give the vertices through the Poisson
// solve; the hair label rendered with the subject's head as occluder is compared with the captured
// hair mask by L1 in every view; J is pulled toward identity (and its normal part, which the
// images cannot see).
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/options.h"
#include "io/capture.h"

namespace gh::geom {

// The fit's settings (also options of fit-hair): the rows of geom/hair_fit_settings.def.
struct HairFitSettings {
#define GH_OPTIONS_DEF "geom/hair_fit_settings.def"
#include "base/option_fields.h"
};
GH_OPTION_JSON(HairFitSettings)

struct FitHairResult {
  TriMesh fitted;
  std::vector<double> iou_before, iou_after;  // per view, at capture resolution
  double mean_iou_before = 0.0, mean_iou_after = 0.0;
  int flipped_faces = 0;
  std::vector<double> loss_curve;  // data term (L1) at every iteration
  int views_used = 0;              // cameras the loss compared
  int render_width = 0, render_height = 0;
};

// Fits `tmpl` to the capture's hair masks; the label rendering runs on torch device `device`
// (cpu, cuda, cuda:N), the Poisson solve on the CPU (one sparse factor; vertices and their
// gradient cross once per iteration). `tmpl` has no degenerate faces (the caller checks, naming
// its file). gh::Error when the fit diverges (non-finite loss or vertices).
FitHairResult FitHairToCapture(const io::Capture& capture, const TriMesh& tmpl,
                               const HairFitSettings& settings, const std::string& device);

// Overlay of `views` cameras spread over the capture: the template's hair mask against the
// captured one (top row) and the fitted mesh's (bottom row); captured-only red, fitted-only blue,
// both dark grey, head light grey.
Image HairFitOverlay(const io::Capture& capture, const TriMesh& tmpl, const TriMesh& fitted,
                     int views);

// Hair IoU of `hair` rendered (with `head` as occluder when non-empty) against seg == 2.
double HairIou(const TriMesh& hair, const TriMesh* head, const Camera& camera,
               const LabelImage& seg);
// Faces whose normal turned against the template's.
int CountFlippedFaces(const TriMesh& tmpl, const Eigen::MatrixX3d& deformed);

}  // namespace gh::geom
