#pragma once
// The evaluation metrics of a trained generator (`render --metrics`): distribution metrics (FID /
// built-in FD, front, back, swap), fidelity to the teacher on held-out seeds, and multi-view
// identity consistency. Each appends a line to metric-<name>.jsonl in the snapshot's run folder.
#include <string>

#include "model/head_renderer.h"

namespace gh {

// What the metrics need (render's options, without the stage).
struct MetricsOptions {
  std::string metrics;         // comma list of fid (all/front/back), fid_swap, fidelity, id
  std::string out;             // folder of the fidelity grid
  std::string device = "cpu";  // torch device of the feature and identity networks
  double trunc = 0.7;          // truncation psi of the identity metric's heads
  double cfg = 1.0;            // CFG factor of the identity metric's heads
  std::string data;            // teacher data set for FID reals ("" = render the teacher)
  int num_samples = 500;       // generated and real images per distribution metric
  std::string feature_net;     // TorchScript feature network (Inception for FID); "" = built-in
  std::string id_net;          // TorchScript face-recognition network for `id`
  std::string eval_seeds = "1000000-1000015";  // held-out subjects of `fidelity`
  int eval_cameras = 4;                        // cameras per held-out subject (360-degree sampler)
  int metric_res = 128;                        // pixels per side of the images the metrics see
};

// OptionError ("metrics") unless every name of the comma list is a known metric.
void CheckMetricList(const std::string& metrics);

// Computes the metrics `options.metrics` names for the renderer's generator.
void RunMetrics(const MetricsOptions& options, HeadRenderer& renderer);

}  // namespace gh
