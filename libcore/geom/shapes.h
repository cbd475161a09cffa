#pragma once
// Simple parametric meshes: development and test shapes for the hair fitting (a cap of a sphere
// stands in for a hair template, a sphere for the head occluder).
#include <Eigen/Core>

#include "base/mesh.h"

namespace gh::geom {

// Cap of a sphere around +y: the pole at centre + radius * y, `rings` rings of `segments` vertices
// down to polar angle `max_polar_rad` (pi gives a closed sphere with a bottom pole). Faces are
// counter-clockwise seen from outside; UVs are the (azimuth, polar) parametrisation.
TriMesh MakeSphereCap(double radius, double max_polar_rad, int rings, int segments,
                      const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());
TriMesh MakeSphere(double radius, int rings, int segments,
                   const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());

}  // namespace gh::geom
