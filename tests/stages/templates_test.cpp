// The templates stage end to end: meshes, manifest, preview, run record, determinism.
#include "stages/templates.h"

#include <gtest/gtest.h>

#include <tuple>

#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/mesh.h"
#include "io/formats.h"
#include "templates/procedural.h"
#include "templates/texel_map.h"
#include "test_util.h"

namespace gh {
namespace {

TEST(TemplatesOptions, CheckNamesTheBadField) {
  stages::TemplatesOptions ok;
  EXPECT_NO_THROW(ok.Check());
  auto expect_field = [](stages::TemplatesOptions o, const std::string& field) {
    try {
      o.Check();
      ADD_FAILURE() << "no error for " << field;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), field);
    }
  };
  stages::TemplatesOptions o;
  o.out = "";
  expect_field(o, "out");
  o = stages::TemplatesOptions();
  o.texture_res = 0;
  expect_field(o, "texture_res");
  o = stages::TemplatesOptions();
  o.preview_res = 5000;
  expect_field(o, "preview_res");
}

TEST(RunTemplates, WritesMeshesManifestPreviewAndRunRecord) {
  test::TempDir dir;
  stages::TemplatesOptions options;
  options.out = (dir / "templates").string();
  options.preview_res = 64;
  options.texture_res = 128;
  SetQuiet(true);
  stages::Templates::Run(options);
  SetQuiet(false);
  const fs::path out(options.out);
  Json manifest = io::ReadManifest(out / "manifest.json", io::kTemplatesFormat);
  TriMesh face = ReadMesh((out / "face.obj").string());
  TriMesh hair = ReadMesh((out / "hair.obj").string());
  const TriMesh face_built = templates::MakeFaceTemplate(),
                hair_built = templates::MakeHairTemplate();
  for (const auto& [name, mesh, built] :
       {std::tuple<std::string, const TriMesh*, const TriMesh*>{"face", &face, &face_built},
        {"hair", &hair, &hair_built}}) {
    const Json& j = manifest.at(name);
    EXPECT_EQ(j.at("num_vertices").get<int>(), built->NumVertices());
    EXPECT_EQ(j.at("num_faces").get<int>(), built->NumFaces());
    EXPECT_EQ(j.at("topology_hash").get<std::string>(), TopologyHash(*built));
    EXPECT_EQ(j.at("texture_res").get<int>(), 128);
    double coverage = j.at("uv_coverage").get<double>();
    EXPECT_NEAR(coverage, templates::BuildTexelMap(*built, 128).NumCovered() / (128.0 * 128.0),
                1e-12);
    EXPECT_LT(j.at("area_distortion").at("p5").get<double>(), 1.0);
    EXPECT_GT(j.at("area_distortion").at("p95").get<double>(), 1.0);
    // The OBJ keeps the mesh: same vertices and faces, the same UV at every corner.
    ASSERT_EQ(mesh->NumVertices(), built->NumVertices());
    ASSERT_EQ(mesh->NumFaces(), built->NumFaces());
    ASSERT_TRUE(mesh->HasUvs());
    EXPECT_TRUE(mesh->faces == built->faces);
    EXPECT_LT((mesh->vertices - built->vertices).cwiseAbs().maxCoeff(), 1e-6);
    for (int f = 0; f < mesh->NumFaces(); ++f) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_LT((mesh->uvs.row(mesh->face_uvs(f, k)) - built->uvs.row(built->face_uvs(f, k)))
                      .cwiseAbs()
                      .maxCoeff(),
                  1e-6);
      }
    }
  }
  Image preview = ReadImage((out / "preview.png").string());
  EXPECT_EQ(preview.width, 3 * 64 + 4 * 4);
  EXPECT_EQ(preview.height, 3 * 64 + 4 * 4);
  EXPECT_TRUE(fs::exists(out / "make-dataset-templates.run.json"));
  EXPECT_THROW(io::ReadManifest(out / "face.obj", io::kTemplatesFormat), InputError);

  // Deterministic: a second run writes the same bytes.
  stages::TemplatesOptions again = options;
  again.out = (dir / "again").string();
  again.preview = false;
  SetQuiet(true);
  stages::Templates::Run(again);
  SetQuiet(false);
  for (const char* file : {"face.obj", "hair.obj", "manifest.json"}) {
    EXPECT_EQ(ReadText(out / file), ReadText(fs::path(again.out) / file)) << file;
  }
  EXPECT_FALSE(fs::exists(fs::path(again.out) / "preview.png"));
  // The front of the face has more texels than the average, as documented.
  EXPECT_GT(manifest.at("face").at("front_texel_density_ratio").get<double>(), 1.0);
}

}  // namespace
}  // namespace gh
