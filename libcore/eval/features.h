#pragma once
// Feature networks for distribution metrics.
// - A TorchScript file given by path (e.g. the Inception-v3 pool features the field uses for FID):
//   called with float images [N, 3, R, R] in [0, 255] (R = input_res, bilinear resize), with
//   `return_features=True` when its forward takes that argument (StyleGAN's detector), and its
//   output flattened to [N, D]. Its metric is named "fid" so numbers are comparable with papers
//   only when the file is the standard Inception network.
// - Without one, a built-in, documented feature space whose metric is named "fd_builtin" so nobody
//   mistakes it for FID: per image at 64 x 64, the 8 x 8 block means of RGB (192), of gradient
//   magnitude (64), and a 4 x 4 x 4 colour histogram of the pixels (64): 320 dimensions.
#include <memory>
#include <string>
#include <vector>

#include "base/image.h"

namespace gh::eval {

class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;
  virtual std::string MetricName() const = 0;  // "fid" or "fd_builtin"
  virtual int Dim() const = 0;
  // Features of RGB images in [0, 1] (3 channels); returns images.size() x Dim() row-major.
  virtual std::vector<float> Extract(const std::vector<Image>& images) = 0;
};

// Loads a TorchScript feature network; throws InputError naming the path when it cannot.
std::unique_ptr<FeatureExtractor> MakeTorchScriptExtractor(const std::string& path,
                                                           const std::string& device = "cpu",
                                                           int input_res = 299);
std::unique_ptr<FeatureExtractor> MakeBuiltinExtractor();

// Identity embeddings for multi-view consistency: a TorchScript face-recognition network given by
// path (images [N, 3, R, R] in [-1, 1], output [N, D]); cosine similarity between views.
class IdentityNetwork {
 public:
  IdentityNetwork(const std::string& path, const std::string& device = "cpu", int input_res = 112);
  ~IdentityNetwork();
  std::vector<float> Embed(const std::vector<Image>& images);  // unit vectors, N x Dim
  int Dim() const { return dim_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int dim_ = 0;
  int input_res_;
};

}  // namespace gh::eval
