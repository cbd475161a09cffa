#include "eval/run_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "eval/distribution_metrics.h"
#include "eval/features.h"
#include "eval/fidelity.h"
#include "eval/metrics.h"
#include "io/formats.h"
#include "io/runrecord.h"
#include "model/train.h"

namespace gh::eval {

namespace {

constexpr const char* kMetricNames[] = {"fid", "fid_swap", "fidelity", "id"};

std::vector<std::string> SplitMetricList(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" "));
    item.erase(item.find_last_not_of(" ") + 1);
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

void AppendMetric(const fs::path& run_dir, const std::string& name, const Json& line) {
  const fs::path path = run_dir / ("metric-" + name + ".jsonl");
  std::ofstream out(path, std::ios::app);
  if (!out) throw Error("cannot append to " + path.string());
  out << line.dump() << "\n";
  out.close();
  if (!out) throw Error("cannot append to " + path.string() + " (disk full?)");
  LogInfo("%s", line.dump().c_str());
}

// Each held-out view's figures, for finding the subjects a model fails on; the log names the
// views of the largest hair colour error.
void WriteFidelityViews(const fs::path& path, const Json& summary, std::vector<Json> views) {
  Json file = io::MakeManifest(io::kFidelityViewsFormat);
  for (const char* key : {"snapshot", "eval_seeds", "eval_cameras", "resolution"})
    file[key] = summary.at(key);
  file["views"] = views;
  WriteJsonAtomic(path, file);
  LogInfo("per-view figures: %s", path.string().c_str());
  auto hair_error = [](const Json& v) {
    return v.at("hair").is_null() ? -1.0 : v.at("hair").at("colour_error").get<double>();
  };
  std::sort(views.begin(), views.end(),
            [&](const Json& a, const Json& b) { return hair_error(a) > hair_error(b); });
  for (size_t i = 0; i < std::min<size_t>(3, views.size()) && hair_error(views[i]) >= 0; ++i) {
    const Json& hair = views[i].at("hair");
    const auto rgb = [&](const char* who) {
      const std::vector<double> c = hair.at(who).get<std::vector<double>>();
      char text[48];
      std::snprintf(text, sizeof(text), "(%.2f, %.2f, %.2f)", c[0], c[1], c[2]);
      return std::string(text);
    };
    LogInfo("  hair colour error %.3f: seed %u camera %d, teacher RGB %s, student %s",
            hair_error(views[i]), views[i].at("seed").get<uint32_t>(),
            views[i].at("camera").get<int>(), rgb("teacher_rgb").c_str(),
            rgb("student_rgb").c_str());
  }
}

// The held-out seeds and cameras of `fidelity` and `id`: the options' own where set, else those
// the snapshot's run scored while it trained (its eval_seeds / eval_cameras), else 16 x 4. So a
// profile's held-out set is declared once, in its training profile.
struct HeldOutSet {
  std::string text;             // as given or recorded, e.g. "1000000-1000063"
  std::vector<uint32_t> seeds;  // parsed
  int cameras = 0;
  std::string source;  // for the log
};

// The set the snapshot's run recorded (text empty when it recorded none), parsed once.
HeldOutSet RecordedHeldOutSet(const model::HeadRenderer& renderer) {
  HeldOutSet run;
  try {
    run.text = renderer.run_options().value("eval_seeds", std::string());
    run.cameras = renderer.run_options().value("eval_cameras", 0);
    if (!run.text.empty()) run.seeds = ParseSeedList(run.text, "eval_seeds");
  } catch (const std::exception& e) {
    throw InputError(
        renderer.snapshot(),
        std::string("bad eval_seeds / eval_cameras in the run's options (") + e.what() + ")");
  }
  return run;
}

HeldOutSet ResolveHeldOutSet(const MetricsOptions& o, const model::HeadRenderer& renderer) {
  HeldOutSet set{o.eval_seeds, {}, o.eval_cameras, "--eval-seeds / --eval-cameras"};
  if (set.text.empty() || set.cameras <= 0) {
    const HeldOutSet run = RecordedHeldOutSet(renderer);
    const bool from_run = !run.text.empty() && run.cameras > 0;
    if (set.text.empty()) set.text = from_run ? run.text : "1000000-1000015";
    if (set.cameras <= 0) set.cameras = from_run ? run.cameras : 4;
    set.source = from_run ? "the run's own where not given"
                          : "the defaults where not given: the run scored no held-out set";
    if (from_run && set.text == run.text) set.seeds = run.seeds;
  }
  if (set.seeds.empty()) set.seeds = ParseSeedList(set.text, "eval_seeds");
  return set;
}

}  // namespace

void CheckMetricList(const std::string& metrics) {
  for (const auto& m : SplitMetricList(metrics)) {
    const bool known =
        std::find(std::begin(kMetricNames), std::end(kMetricNames), m) != std::end(kMetricNames);
    GH_CHECK_OPTION(known, "metrics",
                    "has an unknown metric '" + m + "' (fid, fid_swap, fidelity, id)");
  }
}

void MetricsOptions::Check() const {
  CheckMetricList(metrics);
  GH_CHECK_OPTION(num_samples >= 2, "num_samples", "must be >= 2");
  GH_CHECK_OPTION(eval_cameras >= 0, "eval_cameras", "must be >= 0 (0 = the run's own)");
  GH_CHECK_OPTION(metric_res >= 16 && metric_res <= 1024, "metric_res", "must lie in [16, 1024]");
  if (!eval_seeds.empty()) ParseSeedList(eval_seeds, "eval_seeds");
}

void RunMetrics(const MetricsOptions& o, model::HeadRenderer& renderer) {
  const fs::path run_dir = fs::path(renderer.snapshot()).parent_path();
  const auto names = SplitMetricList(o.metrics);
  auto wants = [&](const char* n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  const bool held_out = wants("fidelity") || (wants("id") && !o.id_net.empty());
  const HeldOutSet held = held_out ? ResolveHeldOutSet(o, renderer) : HeldOutSet{};
  Json base = Json::object();
  base["snapshot"] = fs::path(renderer.snapshot()).filename().string();
  base["timestamp"] = io::NowUtcIso8601();
  if (wants("fid") || wants("fid_swap")) {
    LogHeading("Distribution metrics");
    Json line = base;
    line.update(ComputeDistributionMetrics(o, renderer, wants("fid"), wants("fid_swap")));
    AppendMetric(run_dir, line.at("metric").get<std::string>(), line);
  }
  if (wants("fidelity")) {
    LogHeading("Fidelity to the teacher (held-out seeds)");
    Timer timer;
    LogInfo("held-out set: seeds %s x %d camera%s (%s)", held.text.c_str(), held.cameras,
            held.cameras == 1 ? "" : "s", held.source.c_str());
    FidelitySet set;
    set.seeds = held.seeds;
    set.cameras = held.cameras;
    set.resolution = o.metric_res;
    std::vector<Image> grid;  // per held-out seed (first 8): teacher, student, |error| x 2
    std::vector<Json> views;
    const FidelityEvaluation evaluation(set);
    Json line = base;
    line["metric"] = "fidelity";
    line["results"] = evaluation.Evaluate(renderer, &grid, &views);
    const fs::path grid_path = fs::path(o.out) / "fidelity_grid.png";
    WriteImage(grid_path.string(), MakeGrid(grid, 6, 2, 1.0f));
    LogInfo("fidelity grid (teacher | student | 2 |error|, first camera of each seed): %s",
            grid_path.string().c_str());
    line["num_views"] = evaluation.Views();
    line["eval_seeds"] = held.text;
    line["eval_cameras"] = held.cameras;
    line["resolution"] = o.metric_res;
    line["total_time"] = timer.Seconds();
    WriteFidelityViews(fs::path(o.out) / "fidelity_views.json", line, std::move(views));
    AppendMetric(run_dir, "fidelity", line);
  }
  if (wants("id")) {
    LogHeading("Multi-view identity consistency");
    Json line = base;
    line["metric"] = "id_consistency";
    if (o.id_net.empty()) {
      LogWarn(
          "no --id-net given: multi-view identity consistency needs a face-recognition "
          "TorchScript network (e.g. ArcFace); not computed");
      line["results"] = {{"id_consistency", nullptr}};
      line["skipped"] = "no --id-net given";
    } else {
      IdentityNetwork net(o.id_net, o.device);
      const auto& seeds = held.seeds;
      double total = 0;
      int pairs = 0;
      for (uint32_t seed : seeds) {
        auto [w_hair, w_face] = renderer.MapSeeds({seed}, o.trunc);
        auto out = renderer.Synthesize(w_hair, w_face, o.cfg);
        // Frontal reference against views within the face-visible range (as the paper's protocol).
        std::vector<Camera> cams;
        for (double yaw : {0.0, -30.0, 30.0, -60.0, 60.0}) cams.push_back(OrbitCamera(yaw, 0));
        std::vector<Image> images;
        for (const auto& v : renderer.RenderViews(out, 0, cams, o.metric_res, false))
          images.push_back(v.rgb);
        const auto e = net.Embed(images);
        const int d = net.Dim();
        for (size_t k = 1; k < images.size(); ++k) {
          double dot = 0;
          for (int j = 0; j < d; ++j) dot += e[j] * e[k * d + j];
          total += dot;
          ++pairs;
        }
      }
      line["results"] = {{"id_consistency", total / std::max(pairs, 1)}};
      line["num_pairs"] = pairs;
      line["eval_seeds"] = held.text;
    }
    AppendMetric(run_dir, "id", line);
  }
}

}  // namespace gh::eval
