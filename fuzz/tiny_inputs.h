#pragma once
// Small valid inputs of the LibTorch readers, shared by the seed writer (make_seeds.cpp) and the
// pca target (model_fuzz.cpp), which mutates one file of a whole folder.
#include <string>
#include <vector>

#include "base/mesh.h"
#include "geom/pca.h"
#include "model/generator.h"
#include "model/snapshot_io.h"

namespace gh::fuzz {

// The files WriteHairPca writes for a template with UVs.
inline const std::vector<std::string> kPcaFolderFiles = {
    "pca.json",  "mean.npy", "components.npy", "variances.npy", "explained_variance_ratio.npy",
    "faces.npy", "uvs.npy",  "face_uvs.npy"};

// A PCA of three fits of a tetrahedron with UVs: every file of a pca folder, each a few lines.
inline geom::HairPca TinyPca() {
  TriMesh tmpl;
  tmpl.vertices.resize(4, 3);
  tmpl.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  tmpl.faces.resize(4, 3);
  tmpl.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  tmpl.uvs = tmpl.vertices.leftCols(2) * 0.5;
  tmpl.face_uvs = tmpl.faces;
  std::vector<TriMesh> fits(3, tmpl);
  fits[1].vertices.col(0) *= 1.2;
  fits[2].vertices.col(1) *= 0.9;
  return geom::ComputeHairPca(tmpl, fits, {"s0", "s1", "s2"}, 2);
}

// The records LoadGenerator reads (format, generator_config, G_ema) of a generator a few kB big.
inline void WriteTinySnapshot(const std::string& path) {
  model::GeneratorConfig c;
  c.z_dim = c.w_dim = 8;
  c.mapping_layers = c.geom_layers = 1;
  c.texture_res = 4;
  c.channel_base = 16;
  c.channel_max = 4;
  c.attention_tokens = 2;
  c.attention_heads = 2;
  c.face_vertices = c.hair_vertices = 4;
  c.face_faces = c.hair_faces = 4;
  c.face_texels = c.hair_texels = 3;
  c.pca_components = 2;
  model::Generator g(c);
  torch::serialize::OutputArchive archive, ema;
  archive.write("format", torch::IValue(std::string("3dgh.snapshot")));
  archive.write("generator_config", torch::IValue(Json(g->config()).dump()));
  g->save(ema);
  archive.write("G_ema", ema);
  model::WriteArchiveAtomic(path, archive);
}

}  // namespace gh::fuzz
