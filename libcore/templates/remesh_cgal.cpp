// CGAL isotropic remeshing with a projection onto the implicit template shapes.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Surface_mesh.h>

#include "base/error.h"
#include "templates/cgal_ops.h"

namespace gh::templates {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point3 = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point3>;
namespace PMP = CGAL::Polygon_mesh_processing;

struct Projector {
  const SurfaceMesh* mesh;
  const ProjectFn* project;
  Point3 operator()(SurfaceMesh::Vertex_index v) const {
    const Point3& p = mesh->point(v);
    Eigen::Vector3d q = (*project)(Eigen::Vector3d(p.x(), p.y(), p.z()), mesh->is_border(v));
    return Point3(q.x(), q.y(), q.z());
  }
};

}  // namespace

TriMesh RemeshIsotropic(const TriMesh& mesh, double target_edge_length, int iterations,
                        const ProjectFn& project) {
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> vertex_ids(mesh.NumVertices());
  for (int i = 0; i < mesh.NumVertices(); ++i) {
    vertex_ids[i] =
        sm.add_vertex(Point3(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2)));
  }
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    auto id = sm.add_face(vertex_ids[mesh.faces(f, 0)], vertex_ids[mesh.faces(f, 1)],
                          vertex_ids[mesh.faces(f, 2)]);
    if (id == SurfaceMesh::null_face()) {
      throw Error("RemeshIsotropic: face " + std::to_string(f) + " breaks the manifold");
    }
  }
  PMP::isotropic_remeshing(faces(sm), target_edge_length, sm,
                           PMP::parameters::number_of_iterations(iterations)
                               .relax_constraints(true)
                               .number_of_relaxation_steps(2)
                               .projection_functor(Projector{&sm, &project}));
  sm.collect_garbage();

  TriMesh out;
  out.vertices.resize(sm.number_of_vertices(), 3);
  for (auto v : sm.vertices()) {
    const Point3& p = sm.point(v);
    out.vertices.row(static_cast<int>(v)) << p.x(), p.y(), p.z();
  }
  out.faces.resize(sm.number_of_faces(), 3);
  for (auto f : sm.faces()) {
    int k = 0;
    for (auto v : vertices_around_face(sm.halfedge(f), sm)) {
      out.faces(static_cast<int>(f), k++) = static_cast<int>(v);
    }
    if (k != 3) throw Error("RemeshIsotropic: a non-triangular face came out");
  }
  return out;
}

}  // namespace gh::templates
