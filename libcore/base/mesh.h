#pragma once
// Triangle meshes with optional per-corner UVs, read and written through OpenMesh (OBJ, PLY).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

namespace gh {

struct TriMesh {
  Eigen::MatrixX3d vertices;  // V x 3, world units
  Eigen::MatrixX3i faces;     // F x 3, counter-clockwise seen from outside
  Eigen::MatrixX2d uvs;       // T x 2 texture coordinates in [0, 1] (may be empty)
  Eigen::MatrixX3i face_uvs;  // F x 3 indices into uvs (empty when uvs is empty)

  int NumVertices() const { return static_cast<int>(vertices.rows()); }
  int NumFaces() const { return static_cast<int>(faces.rows()); }
  bool HasUvs() const { return uvs.rows() > 0; }
};

// OBJ or PLY by extension, read by checked readers (base/mesh_read.cpp): throws InputError naming
// the path, line or element and reason for any bad value, index, non-manifold or degenerate face,
// a vertex beyond 1e4 world units, or an empty mesh; never drops or changes a face.
TriMesh ReadMesh(const std::string& path);
void WriteMesh(const std::string& path, const TriMesh& mesh);  // atomic

Eigen::MatrixX3d FaceNormals(const TriMesh& mesh);    // unit; zero for degenerate faces
Eigen::MatrixX3d VertexNormals(const TriMesh& mesh);  // area-weighted, unit
Eigen::VectorXd FaceAreas(const TriMesh& mesh);

struct MeshTopology {
  int num_components = 0;  // connected components over shared vertices
  int num_boundary_loops = 0;
  int num_nonmanifold_edges = 0;  // edges with more than two faces or inconsistent orientation
  int num_nonmanifold_vertices = 0;
  int num_degenerate_faces = 0;  // repeated vertex or area below 1e-12
  int euler_characteristic = 0;  // V - E + F
  bool IsManifold() const { return num_nonmanifold_edges == 0 && num_nonmanifold_vertices == 0; }
};
MeshTopology AnalyseTopology(const TriMesh& mesh);

// FNV-1a over V, F (and the face-UV indices): equal for meshes that share a topology.
std::string TopologyHash(const TriMesh& mesh);

}  // namespace gh
