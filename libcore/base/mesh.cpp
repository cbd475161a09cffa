#include "base/mesh.h"

#include <Eigen/Geometry>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <algorithm>
#include <cstdio>
#include <map>
#include <numeric>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"

namespace gh {

namespace {
struct OmTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  typedef OpenMesh::Vec2d TexCoord2D;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<OmTraits>;

// OpenMesh chats on stdout ("[OBJWriter] : write file"); keep its errors, drop the chatter.
void QuietOpenMesh() {
  static const bool once = [] {
    omout().disable();
    omlog().disable();
    return true;
  }();
  (void)once;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), ::tolower);
  return s;
}
}  // namespace

void WriteMesh(const std::string& path, const TriMesh& mesh) {
  const std::string ext = Lower(fs::path(path).extension().string());
  QuietOpenMesh();
  if (ext != ".obj" && ext != ".ply") throw Error("WriteMesh: " + path + " must be .obj or .ply");
  OmMesh om;
  std::vector<OmMesh::VertexHandle> vhs(mesh.NumVertices());
  for (int i = 0; i < mesh.NumVertices(); ++i) {
    vhs[i] = om.add_vertex(
        OpenMesh::Vec3d(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2)));
  }
  const bool has_uv = mesh.HasUvs();
  // PLY stores UVs per vertex: possible only when every vertex has a single UV.
  bool vertex_uv = has_uv && ext == ".ply";
  std::vector<int> uv_of_vertex(mesh.NumVertices(), -1);
  if (vertex_uv) {
    for (int f = 0; f < mesh.NumFaces() && vertex_uv; ++f)
      for (int c = 0; c < 3; ++c) {
        int& slot = uv_of_vertex[mesh.faces(f, c)];
        if (slot >= 0 && (mesh.uvs.row(slot) - mesh.uvs.row(mesh.face_uvs(f, c))).norm() > 0)
          vertex_uv = false;
        slot = mesh.face_uvs(f, c);
      }
  }
  if (has_uv) {
    om.request_halfedge_texcoords2D();
    om.request_vertex_texcoords2D();
  }
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    auto fh = om.add_face(vhs[mesh.faces(f, 0)], vhs[mesh.faces(f, 1)], vhs[mesh.faces(f, 2)]);
    if (!fh.is_valid()) {
      throw Error("WriteMesh: face " + std::to_string(f) + " of " + path +
                  " is degenerate or non-manifold; refusing to write a mesh that would lose it");
    }
    if (has_uv) {
      int c = 0;
      for (auto heh : om.fh_range(fh)) {
        // fh_range starts at the face's halfedge, whose to-vertex may be any corner: match by
        // vertex.
        const int v = om.to_vertex_handle(heh).idx();
        int corner = 0;
        while (corner < 3 && mesh.faces(f, corner) != v) ++corner;
        const auto uv = mesh.uvs.row(mesh.face_uvs(f, corner));
        om.set_texcoord2D(heh, OpenMesh::Vec2d(uv(0), uv(1)));
        ++c;
      }
    }
  }
  if (has_uv) {
    // Border halfedges belong to no face, but the OBJ writer emits their texcoords too: give each
    // the UV of its to-vertex in the adjacent face, or it writes uninitialised values (garbage
    // `vt` lines, different bytes on every run).
    for (auto heh : om.halfedges()) {
      if (om.is_boundary(heh)) {
        const auto inside = om.prev_halfedge_handle(om.opposite_halfedge_handle(heh));
        om.set_texcoord2D(heh, om.texcoord2D(inside));
      }
    }
  }
  if (vertex_uv) {
    for (int i = 0; i < mesh.NumVertices(); ++i)
      if (uv_of_vertex[i] >= 0) {
        const auto uv = mesh.uvs.row(uv_of_vertex[i]);
        om.set_texcoord2D(vhs[i], OpenMesh::Vec2d(uv(0), uv(1)));
      }
  }
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Default;
  if (has_uv && ext == ".obj") opt += OpenMesh::IO::Options::FaceTexCoord;
  if (vertex_uv) opt += OpenMesh::IO::Options::VertexTexCoord;
  if (ext == ".ply") opt += OpenMesh::IO::Options::Binary;
  // Encoded in memory, then written with every write checked (OpenMesh ignores a full disk).
  std::ostringstream bytes;
  if (!OpenMesh::IO::write_mesh(om, bytes, ext.substr(1), opt, 17))
    throw Error("cannot encode mesh " + path);
  WriteBytesAtomic(path, bytes.str());
}

Eigen::MatrixX3d FaceNormals(const TriMesh& mesh) {
  Eigen::MatrixX3d n(mesh.NumFaces(), 3);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double len = cr.norm();
    if (len > 0) {
      n.row(f) = (cr / len).transpose();
    } else {
      n.row(f).setZero();
    }
  }
  return n;
}

Eigen::VectorXd FaceAreas(const TriMesh& mesh) {
  Eigen::VectorXd areas(mesh.NumFaces());
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    areas(f) = 0.5 * (b - a).cross(c - a).norm();
  }
  return areas;
}

Eigen::MatrixX3d VertexNormals(const TriMesh& mesh) {
  Eigen::MatrixX3d n = Eigen::MatrixX3d::Zero(mesh.NumVertices(), 3);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::RowVector3d cr = (b - a).cross(c - a).transpose();  // area-weighted
    for (int k = 0; k < 3; ++k) n.row(mesh.faces(f, k)) += cr;
  }
  for (int i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    if (len > 0) n.row(i) /= len;
  }
  return n;
}

MeshTopology AnalyseTopology(const TriMesh& mesh) {
  MeshTopology topo;
  const int nv = mesh.NumVertices(), nf = mesh.NumFaces();
  // Union-find over vertices joined by faces.
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::map<std::pair<int, int>, std::vector<int>>
      edge_faces;  // undirected edge -> directed uses (+1 a<b)
  const auto areas = FaceAreas(mesh);
  std::vector<char> used(nv, 0);
  for (int f = 0; f < nf; ++f) {
    const int a = mesh.faces(f, 0), b = mesh.faces(f, 1), c = mesh.faces(f, 2);
    if (a == b || b == c || a == c || areas(f) < 1e-12) ++topo.num_degenerate_faces;
    for (int k = 0; k < 3; ++k) {
      const int u = mesh.faces(f, k), v = mesh.faces(f, (k + 1) % 3);
      used[u] = 1;
      parent[find(u)] = find(v);
      edge_faces[{std::min(u, v), std::max(u, v)}].push_back(u < v ? 1 : -1);
    }
  }
  int components = 0;
  for (int i = 0; i < nv; ++i)
    if (used[i] && find(i) == i) ++components;
  topo.num_components = components;
  // Boundary edges: used once. Non-manifold: more than two, or two with the same direction.
  std::map<int, std::vector<int>> boundary_next;
  std::vector<int> boundary_degree(nv, 0);
  for (const auto& [edge, dirs] : edge_faces) {
    if (dirs.size() > 2 || (dirs.size() == 2 && dirs[0] == dirs[1])) ++topo.num_nonmanifold_edges;
    if (dirs.size() == 1) {
      boundary_next[edge.first].push_back(edge.second);
      boundary_next[edge.second].push_back(edge.first);
      boundary_degree[edge.first]++;
      boundary_degree[edge.second]++;
    }
  }
  // Boundary loops: connected components of the boundary-edge graph.
  std::vector<char> seen(nv, 0);
  for (const auto& [v, nbrs] : boundary_next) {
    if (seen[v]) continue;
    ++topo.num_boundary_loops;
    std::vector<int> stack{v};
    seen[v] = 1;
    while (!stack.empty()) {
      const int x = stack.back();
      stack.pop_back();
      for (int y : boundary_next[x])
        if (!seen[y]) {
          seen[y] = 1;
          stack.push_back(y);
        }
    }
  }
  // Non-manifold vertices: boundary vertices touched by more than two boundary edges (bow ties).
  for (int i = 0; i < nv; ++i)
    if (boundary_degree[i] > 2) ++topo.num_nonmanifold_vertices;
  topo.euler_characteristic = nv - static_cast<int>(edge_faces.size()) + nf;
  return topo;
}

std::string TopologyHash(const TriMesh& mesh) {
  uint64_t h = 1469598103934665603ULL;
  auto mix = [&](int64_t x) {
    for (int i = 0; i < 8; ++i) {
      h ^= static_cast<uint8_t>(x >> (8 * i));
      h *= 1099511628211ULL;
    }
  };
  mix(mesh.NumVertices());
  mix(mesh.NumFaces());
  for (int f = 0; f < mesh.NumFaces(); ++f)
    for (int k = 0; k < 3; ++k) mix(mesh.faces(f, k));
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace gh
