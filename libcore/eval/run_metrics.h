#pragma once
// The evaluation metrics of a trained generator (`render --metrics`): distribution metrics (FID /
// built-in FD, front, back, swap), fidelity to the teacher on held-out seeds, and multi-view
// identity consistency. Each appends a line to metric-<name>.jsonl in the snapshot's run folder.
#include <nlohmann/json.hpp>
#include <string>

#include "base/options.h"
#include "model/head_renderer.h"

namespace gh::eval {

// The options of the metrics (render's --metrics and what they evaluate on).
#define GH_METRICS_OPTIONS(X)                                                                   \
  X(std::string, metrics, "", "", "comma list of fid (all/front/back), fid_swap, fidelity, id") \
  X(std::string, data, "", "", "teacher data set for FID reals (\"\" = render the teacher)")    \
  X(int, num_samples, 500, "", "generated and real images per distribution metric")             \
  X(std::string, feature_net, "", "", "TorchScript feature network (Inception for FID)")        \
  X(std::string, id_net, "", "", "TorchScript face-recognition network for `id`")               \
  X(std::string, eval_seeds, "1000000-1000015", "", "held-out subjects of `fidelity`")          \
  X(int, eval_cameras, 4, "", "cameras per held-out subject (360-degree sampler)")              \
  X(int, metric_res, 128, "px", "pixels per side of the images the metrics see")

// What the metrics need: their options, and four of the renderer's.
struct MetricsOptions {
  GH_OPTION_FIELDS(GH_METRICS_OPTIONS)
  std::string out;             // folder of the fidelity grid
  std::string device = "cpu";  // torch device of the feature and identity networks
  double trunc = 0.7;          // truncation psi of the identity metric's heads
  double cfg = 1.0;            // CFG factor of the identity metric's heads
  void Check() const;          // OptionError naming the field
};

// The metrics options of a stage's options that expand GH_METRICS_OPTIONS and have out, device,
// trunc and cfg.
template <typename Options>
MetricsOptions MetricsOptionsOf(const Options& o) {
  MetricsOptions m;
  OptionsFromJson(nlohmann::json(o), m);  // the GH_METRICS_OPTIONS fields, by name
  m.out = o.out;
  m.device = o.device;
  m.trunc = o.trunc;
  m.cfg = o.cfg;
  return m;
}

// OptionError ("metrics") unless every name of the comma list is a known metric.
void CheckMetricList(const std::string& metrics);

// Computes the metrics `options.metrics` names for the renderer's generator.
void RunMetrics(const MetricsOptions& options, model::HeadRenderer& renderer);

}  // namespace gh::eval
