#pragma once
// The options of the evaluation metrics (no torch: the stage headers include it).
#include <string>

namespace gh {

// What the metrics need: render's output and sampling options and its evaluation options
// (RenderOptions derives from it).
struct MetricsOptions {
  std::string out = "out/render";  // output folder (render's; the fidelity grid goes there)
  double trunc = 0.7;              // truncation psi toward the mean w (1 = none)
  double cfg = 1.0;                // CFG factor omega of the hair branch (1 = conditional)
  std::string device = "cpu";      // torch device: cpu, cuda or cuda:N (CUDA builds)
  // Evaluation (nothing is evaluated unless `metrics` names something).
  std::string metrics;      // comma list of fid (all/front/back), fid_swap, fidelity, id
  std::string data;         // teacher data set for FID reals ("" = render the teacher)
  int num_samples = 500;    // generated and real images per distribution metric
  std::string feature_net;  // TorchScript feature network (Inception for FID); "" = built-in
  std::string id_net;       // TorchScript face-recognition network for `id`
  std::string eval_seeds = "1000000-1000015";  // held-out subjects of `fidelity`
  int eval_cameras = 4;                        // cameras per held-out subject (360-degree sampler)
  int metric_res = 128;                        // pixels per side of the images the metrics see
};

}  // namespace gh
