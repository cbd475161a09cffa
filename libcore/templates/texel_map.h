#pragma once
// GGHead-style UV rasterization: which surface point each texel of a T x T texture stands for, so
// that a texture of Gaussian parameters becomes points on the template (or on any mesh of the same
// topology).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "base/mesh.h"

namespace gh::templates {

// Texel (r, c) sits at uv ((c + 0.5) / T, (r + 0.5) / T): row 0 is v near 0.
struct TexelMap {
  int resolution = 0;           // T
  std::vector<int32_t> face;    // T*T face index of the texel centre; -1 = not kept
  std::vector<float> bary;      // T*T*3 barycentrics of the texel centre in that face (0 if -1)
  std::vector<float> coverage;  // T*T fraction of the texel's area inside the UV charts, [0,1]
  int NumCovered() const;       // texels with face >= 0
};

// Coverage from 4 x 4 subsamples per texel; a texel is kept (face >= 0) when its coverage exceeds
// kTexelMinCoverage, as GGHead keeps only texels fully inside the layout. Throws gh::Error for a
// mesh without UVs or a resolution outside [1, 8192].
constexpr double kTexelMinCoverage = 0.99;
TexelMap BuildTexelMap(const TriMesh& mesh, int resolution);

// The surface point of every kept texel, in texel order (row-major), from `mesh`'s vertex
// positions: works for any vertex positions of the topology the map was built on. Throws gh::Error
// when the map refers to faces the mesh does not have.
Eigen::MatrixX3d TexelPoints(const TriMesh& mesh, const TexelMap& map);

}  // namespace gh::templates
