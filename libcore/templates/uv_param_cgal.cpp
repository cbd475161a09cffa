// CGAL Surface_mesh_parameterization (ARAP) over a Seam_mesh.
#ifndef CGAL_EIGEN3_ENABLED
#define CGAL_EIGEN3_ENABLED 1  // the parameterizers' default sparse solvers are Eigen's
#endif
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_parameterization/ARAP_parameterizer_3.h>
#include <CGAL/Surface_mesh_parameterization/parameterize.h>
#include <CGAL/boost/graph/Seam_mesh.h>

#include <map>
#include <string>

#include "base/error.h"
#include "templates/cgal_ops.h"

namespace gh::templates {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using SmVertex = boost::graph_traits<SurfaceMesh>::vertex_descriptor;
using SmEdge = boost::graph_traits<SurfaceMesh>::edge_descriptor;
using SmHalfedge = boost::graph_traits<SurfaceMesh>::halfedge_descriptor;
using SeamEdgeMap = SurfaceMesh::Property_map<SmEdge, bool>;
using SeamVertexMap = SurfaceMesh::Property_map<SmVertex, bool>;
using SeamMesh = CGAL::Seam_mesh<SurfaceMesh, SeamEdgeMap, SeamVertexMap>;
using SeamHalfedge = boost::graph_traits<SeamMesh>::halfedge_descriptor;
using UvMap = SurfaceMesh::Property_map<SmHalfedge, Kernel::Point_2>;
namespace SMP = CGAL::Surface_mesh_parameterization;

// ARAP's global step solves with the same matrix in every iteration; CGAL's Eigen traits
// refactorise it on every call. This one factorises once per matrix.
class CachedSparseLuTraits : public CGAL::Eigen_solver_traits<
                                 Eigen::SparseLU<CGAL::Eigen_sparse_matrix<double>::EigenType>> {
 public:
  using Base =
      CGAL::Eigen_solver_traits<Eigen::SparseLU<CGAL::Eigen_sparse_matrix<double>::EigenType>>;
  using Base::linear_solver;
  bool linear_solver(const Matrix& A, const Vector& B, Vector& X, NT& D) {
    if (factored_ != &A || factored_rows_ != A.row_dimension()) {
      if (!Base::factor(A, D)) return false;
      factored_ = &A;
      factored_rows_ = A.row_dimension();
    }
    D = 1;
    return Base::linear_solver(B, X);
  }

 private:
  const Matrix* factored_ = nullptr;
  int factored_rows_ = -1;
};

}  // namespace

void ParameterizeArap(TriMesh* mesh, const std::vector<int>& seam) {
  SurfaceMesh sm;
  std::vector<SmVertex> ids(mesh->NumVertices());
  for (int i = 0; i < mesh->NumVertices(); ++i) {
    ids[i] = sm.add_vertex(
        Kernel::Point_3(mesh->vertices(i, 0), mesh->vertices(i, 1), mesh->vertices(i, 2)));
  }
  for (int f = 0; f < mesh->NumFaces(); ++f) {
    if (sm.add_face(ids[mesh->faces(f, 0)], ids[mesh->faces(f, 1)], ids[mesh->faces(f, 2)]) ==
        SurfaceMesh::null_face()) {
      throw Error("ParameterizeArap: face " + std::to_string(f) + " breaks the manifold");
    }
  }
  SeamEdgeMap seam_edges = sm.add_property_map<SmEdge, bool>("e:on_seam", false).first;
  SeamVertexMap seam_vertices = sm.add_property_map<SmVertex, bool>("v:on_seam", false).first;
  SeamMesh seam_mesh(sm, seam_edges, seam_vertices);
  for (size_t i = 1; i < seam.size(); ++i) {
    if (!seam_mesh.add_seam(ids[seam[i - 1]], ids[seam[i]])) {
      throw Error("ParameterizeArap: seam step " + std::to_string(i) +
                  " is not an interior edge of the mesh");
    }
  }
  SmHalfedge border = SurfaceMesh::null_halfedge();
  for (auto h : sm.halfedges()) {
    if (sm.is_border(h)) {
      border = h;
      break;
    }
  }
  if (border == SurfaceMesh::null_halfedge())
    throw Error("ParameterizeArap: the mesh has no border");
  SeamHalfedge bhd(border);

  UvMap uv_map = sm.add_property_map<SmHalfedge, Kernel::Point_2>("h:uv").first;
  using Parameterizer =
      SMP::ARAP_parameterizer_3<SeamMesh, SMP::Two_vertices_parameterizer_3<SeamMesh>,
                                CachedSparseLuTraits>;
  Parameterizer parameterizer(SMP::Two_vertices_parameterizer_3<SeamMesh>(), CachedSparseLuTraits(),
                              /*lambda=*/1000.0, /*iterations=*/50, /*tolerance=*/1e-6);
  SMP::Error_code err = SMP::parameterize(seam_mesh, parameterizer, bhd, uv_map);
  if (err != SMP::OK) {
    throw Error(std::string("ParameterizeArap: CGAL failed: ") + SMP::get_error_message(err));
  }

  // One UV per seam-mesh vertex, numbered in order of first use over the faces (deterministic).
  std::map<SmHalfedge, int> uv_index;
  std::vector<Eigen::Vector2d> uvs;
  mesh->face_uvs.resize(mesh->NumFaces(), 3);
  for (int f = 0; f < mesh->NumFaces(); ++f) {
    SurfaceMesh::Face_index fd(f);
    for (SeamHalfedge hd : halfedges_around_face(halfedge(fd, seam_mesh), seam_mesh)) {
      auto vd = target(hd, seam_mesh);
      int tm_vertex = static_cast<int>(target(hd.tmhd, sm));
      SmHalfedge key = vd;
      auto it = uv_index.find(key);
      if (it == uv_index.end()) {
        const Kernel::Point_2& uv = get(uv_map, vd);
        it = uv_index.emplace(key, static_cast<int>(uvs.size())).first;
        uvs.emplace_back(uv.x(), uv.y());
      }
      int corner = -1;
      for (int k = 0; k < 3; ++k) {
        if (mesh->faces(f, k) == tm_vertex) corner = k;
      }
      if (corner < 0) throw Error("ParameterizeArap: lost track of a face corner");
      mesh->face_uvs(f, corner) = it->second;
    }
  }
  mesh->uvs.resize(static_cast<int>(uvs.size()), 2);
  for (size_t i = 0; i < uvs.size(); ++i) mesh->uvs.row(static_cast<int>(i)) = uvs[i].transpose();
}

}  // namespace gh::templates
