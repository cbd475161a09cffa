#pragma once
// Pictures of a hair PCA: the cumulative explained variance and its shape modes.
#include "base/image.h"
#include "geom/pca.h"

namespace gh::geom {

// Cumulative explained variance over components 0..K (y: 0..1, grid at quarters), 480 x 320.
Image PcaExplainedVariancePlot(const HairPca& pca);
// One row per component (the first `components`, at most those with data), columns -2, 0, +2
// standard deviations seen from the front, then from the side; `cell` pixels per cell. The mean
// alone when there are none.
Image PcaModesPicture(const HairPca& pca, int components, int cell);

}  // namespace gh::geom
