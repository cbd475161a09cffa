#pragma once
// Small picture helpers for the hair stages' reports: line plots drawn on an Image and flat-shaded
// mesh renders (base/raster.h). No text: axes and grid lines carry the scale, the JSON the numbers.
#include <Eigen/Core>
#include <vector>

#include "base/camera.h"
#include "base/image.h"
#include "base/mesh.h"

namespace gh::geom {

struct PlotSeries {
  std::vector<double> x, y;
  Eigen::Vector3f colour{0.1f, 0.3f, 0.8f};
};

// Axes box with `grid_lines` horizontal and vertical grid lines, series clipped to the ranges.
Image LinePlot(const std::vector<PlotSeries>& series, int width, int height, double x_min,
               double x_max, double y_min, double y_max, int grid_lines = 4);

// Thick anti-aliasing-free line in pixel coordinates (x = column).
void DrawLine(Image& image, double x0, double y0, double x1, double y1,
              const Eigen::Vector3f& colour, int thickness = 1);

// Flat-shaded render (headlight Lambert) of one or more meshes, each with its colour, over white.
Image RenderShaded(const std::vector<const TriMesh*>& meshes,
                   const std::vector<Eigen::Vector3f>& colours, const Camera& camera, int width,
                   int height);

// An orbit camera around `centre` that frames a sphere of `radius` (yaw/pitch in degrees).
Camera FramingCamera(const Eigen::Vector3d& centre, double radius, double yaw_deg,
                     double pitch_deg = 0.0);

}  // namespace gh::geom
