#include "geom/pca_figures.h"

#include <algorithm>
#include <cmath>

#include "geom/plot.h"

namespace gh::geom {

Image PcaExplainedVariancePlot(const HairPca& pca) {
  double cumulative = 0.0;
  std::vector<double> xs = {0.0}, ys = {0.0};
  for (int k = 0; k < pca.num_valid_components; ++k) {
    cumulative += pca.explained_variance_ratio[k];
    xs.push_back(k + 1);
    ys.push_back(cumulative);
  }
  return LinePlot({{xs, ys, Eigen::Vector3f(0.1f, 0.3f, 0.8f)}}, 480, 320, 0.0,
                  std::max(1, pca.num_valid_components), 0.0, 1.0, 4);
}

Image PcaModesPicture(const HairPca& pca, int components, int cell) {
  const int shown = std::min(components, pca.num_valid_components);
  const TriMesh mean_mesh = pca.MeshAt(Eigen::VectorXd());
  const Eigen::Vector3d centre = mean_mesh.vertices.colwise().mean().transpose();
  const double radius =
      (mean_mesh.vertices.rowwise() - centre.transpose()).rowwise().norm().maxCoeff();
  std::vector<Image> cells;
  for (int k = 0; k < std::max(shown, 1); ++k) {
    for (double yaw : {0.0, 90.0}) {
      const Camera camera = FramingCamera(centre, 1.15 * radius, yaw);
      for (double sd : {-2.0, 0.0, 2.0}) {
        Eigen::VectorXd theta = Eigen::VectorXd::Zero(std::max(shown, 1));
        if (shown > 0) theta[k] = sd * std::sqrt(pca.variances[k]);
        const TriMesh mesh = shown > 0 ? pca.MeshAt(theta) : mean_mesh;
        const Eigen::Vector3f colour = sd < 0   ? Eigen::Vector3f(0.55f, 0.65f, 0.95f)
                                       : sd > 0 ? Eigen::Vector3f(0.95f, 0.6f, 0.45f)
                                                : Eigen::Vector3f(0.8f, 0.8f, 0.8f);
        cells.push_back(RenderShaded({&mesh}, {colour}, camera, cell, cell));
      }
    }
  }
  return MakeGrid(cells, 6);
}

}  // namespace gh::geom
