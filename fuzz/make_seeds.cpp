// Writes the seed corpora of the fuzz targets: small valid files made by our own writers, one
// folder per target under argv[1].
#include <fstream>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/npy.h"
#include "io/dataset.h"
#include "io/formats.h"
#include "splat/ply.h"
#include "tiny_inputs.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const gh::fs::path root = argv[1];
  auto dir = [&](const char* target) {
    gh::fs::create_directories(root / target);
    return root / target;
  };
  gh::WriteNpy((dir("npy") / "a.npy").string(),
               gh::MakeNpy(std::vector<float>{1, 2, 3, 4, 5, 6}, {2, 3}));
  gh::WriteNpy((dir("npy") / "b.npy").string(), gh::MakeNpy(std::vector<int32_t>{7}, {1}));
  std::vector<gh::KrtCamera> cams;
  for (int i = 0; i < 2; ++i)
    cams.push_back(
        gh::KrtFromCamera(gh::OrbitCamera(40.0 * i, 5.0), 64, 64, "c" + std::to_string(i)));
  gh::WriteKrt((dir("krt") / "cameras.krt").string(), cams);
  gh::TriMesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  mesh.faces.resize(4, 3);
  mesh.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  gh::WriteMesh((dir("obj") / "a.obj").string(), mesh);
  gh::WriteMesh((dir("ply_mesh") / "a.ply").string(), mesh);
  mesh.uvs = mesh.vertices.leftCols(2) * 0.5;
  mesh.face_uvs = mesh.faces;
  gh::WriteMesh((dir("obj") / "uv.obj").string(), mesh);
  gh::WriteMesh((dir("ply_mesh") / "uv.ply").string(), mesh);
  gh::WriteTextAtomic(dir("ply_mesh") / "ascii.ply",
                      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float "
                      "y\nproperty float z\nelement face 1\nproperty list uchar int "
                      "vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  gh::splat::GaussianCloud cloud;
  cloud.means = {0, 0, 0, 0.1f, 0, 0};
  cloud.rgb = {0.5f, 0.5f, 0.5f, 0.2f, 0.3f, 0.4f};
  cloud.opacities = {0.5f, 0.9f};
  cloud.scales = {0.01f, 0.01f, 0.01f, 0.02f, 0.01f, 0.01f};
  cloud.quats = {1, 0, 0, 0, 1, 0, 0, 0};
  gh::splat::WriteGaussianPly((dir("ply_gaussians") / "a.ply").string(), cloud);
  gh::Image image(6, 5, 3, 0.25f);
  image.at(1, 2, 0) = 1.0f;
  gh::WriteImage((dir("png") / "a.png").string(), image);
  gh::WriteLabelImage((dir("png") / "seg.png").string(), gh::LabelImage(4, 4, 2));
  gh::WriteImage((dir("exr") / "a.exr").string(), image);
  gh::WriteTextAtomic(dir("config") / "a.json", "{\"seed\": 3, \"out\": \"x\", \"lr\": 0.5}\n");
  gh::WriteTextAtomic(dir("config") / "a.ini", "[train]\nseed = 3\nout = \"x\"\nlr = 0.5\n");
  gh::Json manifest = gh::io::MakeManifest(gh::io::kCaptureFormat);
  manifest["cameras"] = {"c0", "c1"};
  gh::WriteJsonAtomic(dir("manifest") / "manifest.json", manifest);
  std::vector<gh::io::DatasetEntry> entries(2);
  entries[0].image = "images/000000.png";
  entries[0].label = gh::ToLabel(gh::OrbitCamera(0.0, 0.0));
  entries[1].image = "images/000001.png";
  entries[1].label = gh::ToLabel(gh::OrbitCamera(90.0, 10.0));
  gh::WriteJsonAtomic(dir("dataset_json") / "dataset.json", gh::io::Eg3dLabelsJson(entries));
  // The model targets' inputs start with a byte that says what the rest is (model_fuzz.cpp).
  auto seed = [&](const char* target, const std::string& name, char head, const std::string& body) {
    std::ofstream(dir(target) / name, std::ios::binary) << head << body;
  };
  const gh::fs::path pca = root / "pca_folder";
  gh::geom::WriteHairPca(pca.string(), gh::fuzz::TinyPca());
  for (size_t i = 0; i < gh::fuzz::kPcaFolderFiles.size(); ++i) {
    const std::string& name = gh::fuzz::kPcaFolderFiles[i];
    seed("pca", name, static_cast<char>(i), gh::ReadText(pca / name));
  }
  const gh::fs::path snapshot = root / "snapshot.pt";
  gh::fuzz::WriteTinySnapshot(snapshot.string());
  seed("snapshot", "as_is.pt", 0, gh::ReadText(snapshot));
  seed("snapshot", "crc_fixed.pt", 1, gh::ReadText(snapshot));
  return 0;
}
