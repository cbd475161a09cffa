// The snapshot target links the generator, whose forward pass renders; reading a snapshot never
// renders, and the splatting kernels use GCC's vector __builtin_shuffle (clang cannot build them),
// so the two renderers are stand-ins here that stop the process if ever called.
#include <cstdio>
#include <cstdlib>

#include "geom/mesh_raster.h"
#include "splat/render.h"

namespace gh {
namespace {
[[noreturn]] void NotInFuzzBuild(const char* what) {
  std::fprintf(stderr, "%s is not part of the fuzz build (fuzz/render_stubs.cpp)\n", what);
  std::abort();
}
}  // namespace

RenderOutput RenderGaussians(const torch::Tensor&, const torch::Tensor&, const torch::Tensor&,
                             const torch::Tensor&, const torch::Tensor&, const torch::Tensor&,
                             const torch::Tensor&, const torch::Tensor&, const RasterSettings&) {
  NotInFuzzBuild("RenderGaussians");
}

torch::Tensor RenderMeshLabels(const std::vector<LabelMesh>&, const torch::Tensor&,
                               const torch::Tensor&, int, int) {
  NotInFuzzBuild("RenderMeshLabels");
}

}  // namespace gh
