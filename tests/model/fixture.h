#pragma once
// Small, fast inputs for the model tests: ellipsoid face and hair templates with UV layouts, a hair
// PCA from deformed copies of the hair template, and a tiny teacher dataset.
#include <Eigen/Core>
#include <cmath>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "base/fileio.h"
#include "base/log.h"
#include "base/mesh.h"
#include "geom/pca.h"
#include "io/formats.h"
#include "model/snapshot_io.h"
#include "model/train.h"
#include "stages/teacher.h"

namespace gh::test {

// A (part of an) ellipsoid: longitude x latitude grid, latitude from the top down to vmax * pi,
// UVs in [0.02, 0.98]^2.
// The lines of a run's stats.jsonl, parsed.
inline std::vector<Json> ReadStats(const fs::path& path) {
  std::ifstream in(path);
  std::vector<Json> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(Json::parse(line));
  return lines;
}

inline TriMesh Ellipsoid(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, int nu,
                         int nv, double vmax) {
  TriMesh m;
  const int count = (nu + 1) * (nv + 1);
  m.vertices.resize(count, 3);
  m.uvs.resize(count, 2);
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      const double u = static_cast<double>(i) / nu, v = static_cast<double>(j) / nv;
      const double theta = 2.0 * M_PI * u, phi = M_PI * v * vmax;
      const int id = j * (nu + 1) + i;
      m.vertices.row(id) << centre.x() + radii.x() * std::sin(phi) * std::sin(theta),
          centre.y() + radii.y() * std::cos(phi),
          centre.z() + radii.z() * std::sin(phi) * std::cos(theta);
      m.uvs.row(id) << 0.02 + 0.96 * u, 0.02 + 0.96 * v;
    }
  }
  m.faces.resize(2 * nu * nv, 3);
  int f = 0;
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int a = j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      m.faces.row(f++) << a, c, b;
      m.faces.row(f++) << b, c, d;
    }
  }
  m.face_uvs = m.faces;
  return m;
}

inline TriMesh TestFaceTemplate() {
  return Ellipsoid({0.0, 0.0, 0.0}, {0.2, 0.3, 0.24}, 24, 16, 0.95);
}
inline TriMesh TestHairTemplate() {
  return Ellipsoid({0.0, 0.03, -0.02}, {0.215, 0.29, 0.265}, 24, 12, 0.7);
}

// Hair fits: the template made longer / wider by random amounts; their PCA.
inline geom::HairPca TestHairPca(const TriMesh& hair, int components = 4) {
  std::vector<TriMesh> fits;
  std::vector<std::string> names;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < 8; ++i) {
    TriMesh fit = hair;
    const double a = normal(rng), b = normal(rng), c = normal(rng);
    for (int v = 0; v < fit.NumVertices(); ++v) {
      fit.vertices(v, 1) += 0.04 * a * (0.3 - hair.vertices(v, 1));
      fit.vertices(v, 0) *= 1.0 + 0.08 * b;
      fit.vertices(v, 2) *= 1.0 + 0.08 * b + 0.03 * c;
    }
    fits.push_back(fit);
    names.push_back("fit" + std::to_string(i));
  }
  return geom::ComputeHairPca(hair, fits, names, components);
}

inline void WriteTestTemplates(const fs::path& dir, const TriMesh& face, const TriMesh& hair) {
  fs::create_directories(dir);
  WriteMesh((dir / "face.obj").string(), face);
  WriteMesh((dir / "hair.obj").string(), hair);
  WriteJsonAtomic(dir / "manifest.json", io::MakeManifest(io::kTemplatesFormat));
}

// templates/, pca/ and data/ (subjects x views at res) under root.
inline void WriteTestInputs(const fs::path& root, int subjects, int views, int res) {
  SetQuiet(true);
  const TriMesh face = TestFaceTemplate(), hair = TestHairTemplate();
  WriteTestTemplates(root / "templates", face, hair);
  geom::WriteHairPca((root / "pca").string(), TestHairPca(hair));
  stages::TeacherOptions t;
  t.out = (root / "data").string();
  t.subjects = subjects;
  t.views = views;
  t.res = res;
  t.preview = false;
  stages::Teacher::Run(t);
}

// A snapshot as another tool might write it: the format, `g`'s config and weights as the EMA
// generator, and `options` as the run's options where not null; nothing else.
inline void WriteBareSnapshot(const fs::path& path, model::Generator& g, const char* options) {
  torch::serialize::OutputArchive archive, ema;
  archive.write("format", torch::IValue(std::string(io::kSnapshotFormat.name)));
  archive.write("generator_config", torch::IValue(Json(g->config()).dump()));
  g->save(ema);
  archive.write("G_ema", ema);
  if (options) archive.write("options", torch::IValue(std::string(options)));
  model::WriteArchiveAtomic(path.string(), archive);
}

// Options of a very small model on the test inputs.
inline model::TrainOptions TinyTrainOptions(const fs::path& root, const std::string& out) {
  model::TrainOptions o;
  o.data = (root / "data").string();
  o.templates = (root / "templates").string();
  o.pca = (root / "pca").string();
  o.out = out;
  o.threads = 1;
  o.w_dim = 32;
  o.texture_res = 16;
  o.g_channel_base = 256;
  o.g_channel_max = 32;
  o.attention_tokens = 4;
  o.attention_heads = 2;
  o.scale_cap_mm = 40.0;
  o.scale_max_mm = 20.0;
  o.image_res = 32;
  o.d_channel_base = 256;
  o.d_channel_max = 32;
  o.d_cmap_dim = 16;
  o.d_mapping_layers = 1;
  o.batch = 2;
  o.blur_init_sigma = 0.5;
  o.blur_fade_kimg = 0.01;
  o.gpc_ramp_kimg = 0.01;
  o.ema_kimg = 0.01;
  o.r1_interval = 2;
  o.grid_seeds = "0-1";
  o.grid_yaws = 2;
  o.eval_seeds = "";
  o.eval_cameras = 0;
  o.loader_threads = 1;
  return o;
}

}  // namespace gh::test
