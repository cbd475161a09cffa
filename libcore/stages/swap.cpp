#include "stages/swap.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "io/runrecord.h"
#include "io/seed_pairs.h"
#include "io/viewer.h"
#include "model/head_renderer.h"
#include "splat/ply.h"

namespace gh::stages {
namespace {

// The rows of one pair's swap grid: each row synthesises a head, writes its views (and with
// --ply or --viewer its Gaussians) under `dir`, and adds its RGB views to the grid.
class SwapGrid {
 public:
  SwapGrid(const SwapOptions& o, model::HeadRenderer& renderer, const fs::path& dir,
           const std::vector<double>& yaws, std::vector<io::ViewerHead>* viewer_heads)
      : o_(o), renderer_(renderer), dir_(dir), yaws_(yaws), viewer_heads_(viewer_heads) {
    for (double yaw : yaws) cams_.push_back(OrbitCamera(yaw, o.pitch));
  }

  // With --viewer every row's Gaussians are exported: the page shows each head it lists.
  void AddRow(const torch::Tensor& w_hair, const torch::Tensor& w_face, double omega,
              const std::string& prefix, bool swap_row, uint32_t row_face, uint32_t row_hair,
              const std::string& title) {
    auto out = renderer_.Synthesize(w_hair, w_face, omega);
    if (o_.viewer || (o_.ply && swap_row)) {
      const std::string stem = prefix + "_gaussians_";
      for (const char* part : {"all", "hair", "face"}) {
        splat::WriteGaussianPly((dir_ / (stem + part + ".ply")).string(),
                                renderer_.ExportGaussians(out, 0, part));
      }
      viewer_heads_->push_back({title, row_face, row_hair, omega, dir_ / (stem + "all.ply"),
                                dir_ / (stem + "face.ply"), dir_ / (stem + "hair.ply")});
    }
    const auto views = renderer_.RenderViews(out, 0, cams_, o_.res, false);
    for (size_t k = 0; k < views.size(); ++k) {
      cells_.push_back(views[k].rgb);
      const std::string view = prefix + "_" + YawName(yaws_[k]);
      WriteImage((dir_ / (view + "_rgb.png")).string(), views[k].rgb);
      WriteImage((dir_ / (view + "_seg.png")).string(), ColorizeSegmentation(views[k].seg));
    }
  }

  // Latent interpolation strip: lerp one latent from the face seed's to the hair seed's, keep
  // the other; frontal views at `omega`.
  void WriteStrip(const torch::Tensor& wh_face, const torch::Tensor& wf_face,
                  const torch::Tensor& wh_hair, const torch::Tensor& wf_hair, double omega) {
    std::vector<Image> strip;
    for (int s = 0; s < o_.steps; ++s) {
      const double t = static_cast<double>(s) / (o_.steps - 1);
      torch::Tensor w_hair = o_.interpolate == "hair" ? torch::lerp(wh_face, wh_hair, t) : wh_face;
      torch::Tensor w_face = o_.interpolate == "face" ? torch::lerp(wf_face, wf_hair, t) : wf_face;
      auto out = renderer_.Synthesize(w_hair, w_face, omega);
      for (const auto& v : renderer_.RenderViews(out, 0, {cams_.front()}, o_.res, false))
        strip.push_back(v.rgb);
    }
    WriteImage((dir_ / ("lerp_" + o_.interpolate + ".png")).string(),
               MakeGrid(strip, o_.steps, 2, 1.0f));
  }

  void WriteGrid() const {
    WriteImage((dir_ / "swap_grid.png").string(),
               MakeGrid(cells_, static_cast<int>(yaws_.size()), 2, 1.0f));
  }

 private:
  const SwapOptions& o_;
  model::HeadRenderer& renderer_;
  fs::path dir_;
  std::vector<double> yaws_;
  std::vector<Camera> cams_;
  std::vector<Image> cells_;
  std::vector<io::ViewerHead>* viewer_heads_;
};

// A seed met in several pairs was exported in each pair's folder: the page lists it once.
std::vector<io::ViewerHead> UniqueHeads(const std::vector<io::ViewerHead>& heads) {
  std::vector<io::ViewerHead> unique;
  for (const io::ViewerHead& h : heads) {
    const bool seen = std::any_of(unique.begin(), unique.end(), [&](const io::ViewerHead& u) {
      return u.face_seed == h.face_seed && u.hair_seed == h.hair_seed && u.omega == h.omega;
    });
    if (!seen) unique.push_back(h);
  }
  return unique;
}

}  // namespace

void SwapOptions::Check() const {
  CheckViewOptions(*this);
  GH_CHECK_OPTION(face_seed >= 0, "face_seed", "must be >= 0");
  GH_CHECK_OPTION(hair_seed >= 0, "hair_seed", "must be >= 0");
  for (double w : model::ParseNumberList(cfg, "cfg")) {
    GH_CHECK_OPTION(w >= -1.0 && w <= 3.0, "cfg", "factors must lie in [-1, 3]");
  }
  model::ParseNumberList(yaws, "yaws");
  GH_CHECK_OPTION(interpolate.empty() || interpolate == "hair" || interpolate == "face",
                  "interpolate", "must be hair or face");
  GH_CHECK_OPTION(steps >= 2 && steps <= 64, "steps", "must lie in [2, 64]");
  if (!pairs.empty()) RequireFile(pairs, "pairs file");
}

void Swap::Run(const SwapOptions& o) {
  Timer timer;
  LogHeading("swap");
  model::HeadRenderer renderer(o.network, o.device, o.threads);
  const auto omegas = model::ParseNumberList(o.cfg, "cfg");
  const auto yaws = model::ParseNumberList(o.yaws, "yaws");
  const fs::path out_dir(o.out);
  RequireWritableDir(out_dir, "out");
  RemoveStaleTemps(out_dir);  // a killed run's temporaries
  io::WriteRunRecord(out_dir, "swap", Json(o));
  const auto pairs = o.pairs.empty() ? std::vector<io::SeedPair>{{o.face_seed, o.hair_seed}}
                                     : io::ReadSeedPairs(o.pairs);
  std::vector<io::ViewerHead> viewer_heads;
  Progress progress("pairs", static_cast<long>(pairs.size()));
  for (const auto& [face_seed, hair_seed] : pairs) {
    char name[64];
    std::snprintf(name, sizeof(name), "face%04u_hair%04u", face_seed, hair_seed);
    const fs::path dir = out_dir / name;
    fs::create_directories(dir);
    RemoveStaleTemps(dir);
    auto [wh_face, wf_face] = renderer.MapSeeds({face_seed}, o.trunc);
    auto [wh_hair, wf_hair] = renderer.MapSeeds({hair_seed}, o.trunc);
    // Rows: the face seed as generated, the hair seed as generated, then the swap per omega.
    SwapGrid grid(o, renderer, dir, yaws, &viewer_heads);
    const std::string face_name = "seed " + std::to_string(face_seed);
    const std::string hair_name = "seed " + std::to_string(hair_seed);
    grid.AddRow(wh_face, wf_face, 1.0, "face_source", false, face_seed, face_seed,
                face_name + " (face source)");
    grid.AddRow(wh_hair, wf_hair, 1.0, "hair_source", false, hair_seed, hair_seed,
                hair_name + " (hair source)");
    std::string rows = "face seed, hair seed";
    for (double omega : omegas) {
      char prefix[32];
      std::snprintf(prefix, sizeof(prefix), "swap_cfg%.2f", omega);
      char title[96];
      std::snprintf(title, sizeof(title), "face %u + hair %u, omega %.2f", face_seed, hair_seed,
                    omega);
      grid.AddRow(wh_hair, wf_face, omega, prefix, true, face_seed, hair_seed, title);
      char text[48];
      std::snprintf(text, sizeof(text), ", swap at omega %g", omega);
      rows += text;
    }
    grid.WriteGrid();
    LogInfo("%s: rows %s; columns yaw %s", (dir / "swap_grid.png").c_str(), rows.c_str(),
            o.yaws.c_str());
    if (!o.interpolate.empty()) grid.WriteStrip(wh_face, wf_face, wh_hair, wf_hair, omegas.back());
    progress.Step();
  }
  progress.Finish();
  if (o.viewer) {
    io::WriteViewer(out_dir, "swap", renderer.snapshot(), OrbitCamera(0, o.pitch),
                    UniqueHeads(viewer_heads));
  }
  LogInfo("wrote %zu swaps to %s in %s", pairs.size(), o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
