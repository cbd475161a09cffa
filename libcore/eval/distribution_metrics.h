#pragma once
// The distribution metrics of `render --metrics fid,fid_swap`: the Frechet distance between the
// feature statistics of real and generated images, overall and for front / back views (EG3D's and
// the paper's FID-front / FID-back), and with swapped hair (FID-swap).
//
// They stream: reals are read (or rendered by the procedural teacher) and fakes generated in
// batches on a background thread, each batch's features go into running means and covariances
// (FeatureStats) and the images are dropped. Memory is that of a few batches and the statistics
// (dim x dim doubles per set), independent of the number of samples; what grows with it is only the
// list of the reals' cameras (the fakes are drawn from them, as EG3D does), 200 bytes per sample.
#include <nlohmann/json.hpp>

#include "eval/run_metrics.h"
#include "model/head_renderer.h"

namespace gh::eval {

// Results keyed "<metric>_all", "_front", "_back", "_swap" (metric = "fid" with a feature network,
// "fd_builtin" without), plus counts, the time and the peak memory, as one metric-file line.
nlohmann::json ComputeDistributionMetrics(const MetricsOptions& options,
                                          model::HeadRenderer& renderer, bool fid, bool fid_swap);

}  // namespace gh::eval
