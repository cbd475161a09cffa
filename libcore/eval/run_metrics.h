#pragma once
// The evaluation metrics of a trained generator (`render --metrics`): distribution metrics (FID /
// built-in FD, front, back, swap), fidelity to the teacher on held-out seeds, and multi-view
// identity consistency. Each appends a line to metric-<name>.jsonl in the snapshot's run folder.
#include <nlohmann/json.hpp>
#include <string>

#include "base/options.h"
#include "model/head_renderer.h"

namespace gh::eval {

// What the metrics need: their options, and four of the renderer's.
struct MetricsOptions {
#define GH_OPTIONS_DEF "eval/metrics_options.def"  // render's --metrics and what they evaluate on
#include "base/option_fields.h"
  std::string out;             // folder of the fidelity grid
  std::string device = "cpu";  // torch device of the feature and identity networks
  double trunc = 0.7;          // truncation psi of the identity metric's heads
  double cfg = 1.0;            // CFG factor of the identity metric's heads
  void Check() const;          // OptionError naming the field
};

// The metrics options of a stage's options that include eval/metrics_options.def and have out,
// device, trunc and cfg.
template <typename Options>
MetricsOptions MetricsOptionsOf(const Options& o) {
  MetricsOptions m;
  OptionsFromJson(nlohmann::json(o), m);  // the metrics_options.def fields, by name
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
