#pragma once
// `render`: multi-view and 360-degree renders of a trained generator's heads (RGB, alpha,
// segmentation, depth, hair-mesh normals), a contact sheet, .ply / OBJ exports, the viewer page,
// and the evaluation metrics (eval/run_metrics.h).
#include <string>

#include "base/options.h"
#include "eval/run_metrics.h"
#include "stages/view_options.h"

namespace gh::stages {

#define GH_RENDER_OPTIONS(X)                                                                \
  GH_VIEW_OPTIONS(X)                                                                        \
  X(std::string, seeds, "0-3", "", "seeds of z (numpy RandomState), e.g. 0-99,120")         \
  X(std::string, out, "out/render", "", "output folder")                                    \
  X(std::string, yaws, "0,45,90,135,180", "deg", "view yaws, 0 = frontal, views per seed")  \
  X(int, turntable, 0, "frames", "frames of a 360-degree turntable per seed (0 = none)")    \
  X(double, cfg, 1.0, "", "CFG factor omega of the hair branch (1 = conditional)")          \
  X(bool, mesh, false, "", "write the hair and face meshes (OBJ, with the template's UVs)") \
  X(bool, normals, true, "", "render the hair-mesh normal map per view")                    \
  GH_METRICS_OPTIONS(X)

GH_OPTIONS_STRUCT(RenderOptions, GH_RENDER_OPTIONS);

struct Render {
  GH_STAGE(RenderOptions, "render",
           "Render heads of a trained 3DGH generator, export them, evaluate it");
  static void Run(const Options& options);
};

}  // namespace gh::stages
