#pragma once
// What users do with a trained generator: sample heads from seeds, render them from any camera
// (RGB, alpha, segmentation, depth, hair-mesh normals), export Gaussians and meshes. Shared by
// `render` and `swap`.
#include <torch/torch.h>

#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "model/generator.h"
#include "splat/ply.h"

namespace gh::model {

// Everything one view of one head gives.
struct HeadView {
  Image rgb;           // 3 channels, white background
  Image alpha;         // 1 channel, accumulated opacity
  LabelImage seg;      // alpha > 0.5: 1 face / 2 hair, the larger weight; else 0 background
  Image depth;         // 1 channel, expected camera z (world units) where alpha > 0.5, else 0
  Image hair_normals;  // 3 channels, camera-space normals of the hair mesh (face mesh grey,
                       // occluding)
};

// The segmentation of a render: weights [3, H, W] (background, face, hair, as splatted one-hot
// features) and alpha [H, W], float32 on the CPU. Background where alpha <= 0.5, else the label
// of the larger of the face and hair weights.
LabelImage SegFromWeights(const torch::Tensor& weights, const torch::Tensor& alpha);

// Visualisations of a view for contact sheets.
Image DepthToImage(const Image& depth);  // near bright, far dark, background white

// A generator loaded from a snapshot, with the usual sampling conventions: z from seeds as numpy's
// RandomState, the mapping conditioned on the frontal camera (EG3D's generation scripts),
// truncation toward the tracked w average.
class HeadRenderer {
 public:
  HeadRenderer(const std::string& snapshot_path, const std::string& device, int threads);
  // A generator in memory (a training run's EMA generator: shared, not copied); no snapshot path.
  HeadRenderer(model::Generator generator, const torch::Device& device);

  // w_hair, w_face for seeds [B, w_dim] each.
  std::pair<torch::Tensor, torch::Tensor> MapSeeds(const std::vector<uint32_t>& seeds, double psi);
  // Gaussians and hair mesh for given latents; omega is the CFG factor of the hair branch.
  model::GeneratorOutput Synthesize(const torch::Tensor& w_hair, const torch::Tensor& w_face,
                                    double omega);
  // Renders item `index` of `out` from each camera.
  std::vector<HeadView> RenderViews(const model::GeneratorOutput& out, int index,
                                    const std::vector<Camera>& cameras, int resolution,
                                    bool with_normals);
  // Renders every item of `out` from its own camera (batched), RGB only.
  std::vector<Image> RenderRgb(const model::GeneratorOutput& out,
                               const std::vector<Camera>& cameras, int resolution);

  // Gaussians of item `index`: "all", "hair" or "face".
  splat::GaussianCloud ExportGaussians(const model::GeneratorOutput& out, int index,
                                       const std::string& part) const;
  TriMesh HairMesh(const model::GeneratorOutput& out, int index) const;
  TriMesh FaceMesh() const;

  model::Generator& generator() { return generator_; }
  const std::string& snapshot() const { return snapshot_; }
  // The options of the snapshot's training run (an empty object for a generator in memory).
  const Json& run_options() const { return run_options_; }

 private:
  void ReadTemplates();
  std::string snapshot_;
  Json run_options_ = Json::object();
  torch::Device device_;
  model::Generator generator_{nullptr};
  TriMesh face_template_, hair_template_;
};

// Parses "0,45,90" (degrees) into numbers; OptionError naming `field` on bad input.
std::vector<double> ParseNumberList(const std::string& text, const std::string& field);
// Cameras as the generator's conditioning labels: [B, 25] float32 (conventions.md).
torch::Tensor CameraLabelsTensor(const std::vector<Camera>& cameras);
// Resolves a --network argument: a snapshot file, or a run folder (its newest snapshot).
std::string ResolveSnapshot(const std::string& network);

}  // namespace gh::model
