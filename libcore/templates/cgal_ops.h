#pragma once
// The two CGAL steps of the template build, behind a CGAL-free interface (CGAL headers stay in
// remesh_cgal.cpp and uv_param_cgal.cpp, the only files that compile them).
#include <Eigen/Core>
#include <functional>
#include <vector>

#include "base/mesh.h"

namespace gh::templates {

// Maps a vertex position back onto the intended surface; `on_border` for vertices of a border.
using ProjectFn = std::function<Eigen::Vector3d(const Eigen::Vector3d& point, bool on_border)>;

// CGAL isotropic remeshing (split, collapse, flip, tangential relaxation) towards edges of
// `target_edge_length`; moved and created vertices go through `project`; borders are remeshed and
// relaxed along themselves. Returns a compact mesh (no UVs). Throws gh::Error when `mesh` is not a
// valid oriented 2-manifold.
TriMesh RemeshIsotropic(const TriMesh& mesh, double target_edge_length, int iterations,
                        const ProjectFn& project);

// ARAP parameterisation (CGAL Surface_mesh_parameterization, free border, lambda = 1000) of a disc
// mesh, cut first along `seam`: a path of vertex indices along edges that starts at a border vertex
// and runs through interior vertices (empty: no cut). Fills mesh->uvs (raw parameter-plane
// coordinates, not yet fitted into [0,1]^2) and mesh->face_uvs; a vertex on the seam gets one UV
// per side. Throws gh::Error if CGAL fails.
void ParameterizeArap(TriMesh* mesh, const std::vector<int>& seam);

}  // namespace gh::templates
