#pragma once
// `fit-hair`: deforms the hair template to one subject's capture (geom/fit_hair.h) and writes the
// fitted mesh, <stem>.fit.json (io::kHairFitReportFormat), <stem>.overlay.png and a run record.
#include <string>

#include "base/options.h"
#include "geom/fit_hair.h"

namespace gh::stages {

#define GH_FIT_HAIR_OPTIONS(X)                                                                  \
  X(std::string, capture, "", "", "subject capture folder (manifest.json, cameras.krt, seg/)")  \
  X(std::string, template_mesh, "", Alias("--template"), "hair template mesh (hair.obj)")       \
  X(std::string, out, "", "",                                                                   \
    "fitted mesh (.ply or .obj); <stem>.fit.json and .overlay.png beside it")                   \
  GH_HAIR_FIT_SETTINGS(X)                                                                       \
  X(int, threads, 1, "", "OpenMP threads for rendering (1 = one core per subject)")             \
  X(std::string, device, "cpu", "", "torch device of the label rendering: cpu, cuda or cuda:N") \
  X(int, overlay_views, 4, "", "views in the overlay PNG")

GH_OPTIONS_STRUCT(FitHairOptions, GH_FIT_HAIR_OPTIONS);

struct FitHair {
  GH_STAGE(FitHairOptions, "fit-hair",
           "Fit the hair template to a subject's multi-view hair segmentation.");
  static geom::FitHairResult Run(const Options& options);
};

}  // namespace gh::stages
