// The snapshot target links the generator, whose forward pass renders; reading a snapshot never
// renders, and the splatting kernels use GCC's vector __builtin_shuffle (clang cannot build them),
// so the two renderers are stand-ins here that stop the process if ever called.
#include <cstdio>
#include <cstdlib>

#include "geom/mesh_raster.h"
#include "splat/render.h"

namespace gh {
namespace {
[[noreturn]] void RendererCalled(const char* what) {
  std::fprintf(stderr, "%s called while reading an input: the fuzz targets link no renderer\n",
               what);
  std::abort();
}
}  // namespace

splat::RenderOutput splat::RenderGaussians(const torch::Tensor&, const torch::Tensor&,
                                           const torch::Tensor&, const torch::Tensor&,
                                           const torch::Tensor&, const torch::Tensor&,
                                           const torch::Tensor&, const torch::Tensor&,
                                           const splat::RasterSettings&) {
  RendererCalled("RenderGaussians");
}

torch::Tensor geom::RenderMeshLabels(const std::vector<geom::LabelMesh>&, const torch::Tensor&,
                                     const torch::Tensor&, int, int) {
  RendererCalled("RenderMeshLabels");
}

}  // namespace gh
