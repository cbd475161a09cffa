#pragma once
// The evaluation metrics of a trained generator (`render --metrics`): distribution metrics (FID /
// built-in FD, front, back, swap), fidelity to the teacher on held-out seeds, and multi-view
// identity consistency. Each appends a line to metric-<name>.jsonl in the snapshot's run folder.
#include <string>

#include "eval/metrics_options.h"
#include "model/head_renderer.h"

namespace gh {

// OptionError ("metrics") unless every name of the comma list is a known metric.
void CheckMetricList(const std::string& metrics);

// Computes the metrics `options.metrics` names for the renderer's generator.
void RunMetrics(const MetricsOptions& options, HeadRenderer& renderer);

}  // namespace gh
