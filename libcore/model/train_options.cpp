#include "model/train_options.h"

#include <cmath>
#include <cstdlib>

#include "base/error.h"
#include "base/fileio.h"
#include "base/rng.h"

namespace gh::model {

void TrainOptions::Check() const {
  const Json all = *this;
  for (const auto& [key, value] : all.items()) {  // no option may be inf or nan
    GH_CHECK_OPTION(!value.is_number_float() || std::isfinite(value.get<double>()), key,
                    "must be a finite number");
  }
  GH_CHECK_OPTION(!data.empty(), "data", "is required (a dataset folder from make-dataset)");
  GH_CHECK_OPTION(!templates.empty(), "templates", "is required (make-dataset templates)");
  GH_CHECK_OPTION(!pca.empty(), "pca", "is required (build-pca output folder)");
  GH_CHECK_OPTION(!out.empty(), "out", "is required (the run folder)");
  GH_CHECK_OPTION(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0, "device",
                  "must be cpu, cuda or cuda:N");
  GH_CHECK_OPTION(threads >= 1, "threads", "must be at least 1");
  GH_CHECK_OPTION(seed >= 0, "seed", "must be non-negative");
  GH_CHECK_OPTION(w_dim >= 8, "w_dim", "must be at least 8");
  GH_CHECK_OPTION(mapping_layers >= 1, "mapping_layers", "must be at least 1");
  GH_CHECK_OPTION(mapping_lr_mult > 0.0 && mapping_lr_mult <= 10.0, "mapping_lr_mult",
                  "must be in (0, 10]");
  auto pow2 = [](int v) { return v >= 4 && (v & (v - 1)) == 0; };
  GH_CHECK_OPTION(pow2(texture_res), "texture_res", "must be a power of two >= 4");
  GH_CHECK_OPTION(pow2(image_res) && image_res >= 8, "image_res", "must be a power of two >= 8");
  GH_CHECK_OPTION(g_channel_base >= 4 && g_channel_max >= 1, "g_channel_base",
                  "and g_channel_max must be positive");
  GH_CHECK_OPTION(d_channel_base >= 4 && d_channel_max >= 1, "d_channel_base",
                  "and d_channel_max must be positive");
  GH_CHECK_OPTION(attention_tokens >= 1 && w_dim % attention_tokens == 0, "attention_tokens",
                  "must divide w_dim");
  GH_CHECK_OPTION(attention_heads >= 1, "attention_heads", "must be at least 1");
  for (int res = 4; res <= texture_res; res *= 2) {
    GH_CHECK_OPTION(std::min(g_channel_base / res, g_channel_max) % attention_heads == 0,
                    "attention_heads", "must divide the synthesis channels at every resolution");
  }
  GH_CHECK_OPTION(face_offset_clamp_mm > 0 && hair_offset_clamp_mm > 0, "face_offset_clamp_mm",
                  "and hair_offset_clamp_mm must be positive");
  GH_CHECK_OPTION(scale_cap_mm > 0, "scale_cap_mm", "must be positive");
  GH_CHECK_OPTION(scale_init_mm >= 0 && scale_init_mm < scale_cap_mm, "scale_init_mm",
                  "must lie in [0, scale_cap_mm)");
  GH_CHECK_OPTION(scale_init_normal_ratio > 0 && scale_init_normal_ratio <= 1,
                  "scale_init_normal_ratio", "must lie in (0, 1]");
  GH_CHECK_OPTION(d_cmap_dim >= 1 && d_mapping_layers >= 1, "d_cmap_dim",
                  "and d_mapping_layers must be positive");
  GH_CHECK_OPTION(mbstd_group >= 1, "mbstd_group", "must be at least 1");
  GH_CHECK_OPTION(batch >= 1, "batch", "must be at least 1");
  // Finite and in a sane range: inf or 1e30 would run no step, or train on NaN losses.
  GH_CHECK_OPTION(total_kimg > 0 && total_kimg <= 1e6, "total_kimg", "must lie in (0, 1e6]");
  GH_CHECK_OPTION(std::isfinite(lr_decay_kimg) && lr_decay_kimg >= 0 && lr_decay_kimg <= total_kimg,
                  "lr_decay_kimg", "must lie in [0, total_kimg]");
  GH_CHECK_OPTION(g_lr > 0 && g_lr <= 1 && d_lr > 0 && d_lr <= 1, "g_lr",
                  "and d_lr must lie in (0, 1]");
  GH_CHECK_OPTION(std::isfinite(ema_kimg) && ema_kimg <= 1e6, "ema_kimg", "must be finite");
  GH_CHECK_OPTION(std::isfinite(mapping_lr_mult) && mapping_lr_mult > 0 && mapping_lr_mult <= 1e3,
                  "mapping_lr_mult", "must lie in (0, 1000]");
  GH_CHECK_OPTION(adam_beta1 >= 0 && adam_beta1 < 1 && adam_beta2 > 0 && adam_beta2 < 1,
                  "adam_beta1", "and adam_beta2 must lie in [0, 1)");
  GH_CHECK_OPTION(r1_gamma >= 0 && r1_gamma <= 1e6, "r1_gamma", "must lie in [0, 1e6]");
  GH_CHECK_OPTION(r1_interval >= 1, "r1_interval", "must be at least 1");
  GH_CHECK_OPTION(ema_rampup >= 0 && std::isfinite(ema_rampup), "ema_rampup",
                  "must be finite and non-negative");
  GH_CHECK_OPTION(blur_init_sigma >= 0 && blur_init_sigma <= 1e3 && blur_fade_kimg >= 0 &&
                      std::isfinite(blur_fade_kimg),
                  "blur_init_sigma", "and blur_fade_kimg must be finite and non-negative");
  GH_CHECK_OPTION(gpc_prob >= 0 && gpc_prob <= 1, "gpc_prob", "must lie in [0, 1]");
  GH_CHECK_OPTION(gpc_ramp_kimg >= 0 && std::isfinite(gpc_ramp_kimg), "gpc_ramp_kimg",
                  "must be finite and non-negative");
  GH_CHECK_OPTION(face_drop_prob >= 0 && face_drop_prob < 1, "face_drop_prob",
                  "must lie in [0, 1)");
  GH_CHECK_OPTION(balance_hair_colour >= 0 && balance_hair_colour <= 4, "balance_hair_colour",
                  "must lie in [0, 4]");
  GH_CHECK_OPTION(balance_bandwidth >= 0.02 && balance_bandwidth <= 1, "balance_bandwidth",
                  "must lie in [0.02, 1] (RGB units)");
  GH_CHECK_OPTION(std::isfinite(balance_until_kimg) && balance_until_kimg <= 1e6,
                  "balance_until_kimg", "must be finite and at most 1e6 (< 0: the whole run)");
  for (double l : {lambda_adv, lambda_rgb, lambda_rgb_l2, lambda_region_colour, lambda_mask,
                   lambda_seg, lambda_seg_mesh, lambda_pos, lambda_scale, lambda_uv}) {
    GH_CHECK_OPTION(l >= 0 && l <= 1e6, "lambda_*", "loss weights must lie in [0, 1e6]");
  }
  GH_CHECK_OPTION(scale_min_mm > 0 && scale_max_mm > scale_min_mm && scale_max_mm <= 1e4,
                  "scale_max_mm", "must exceed scale_min_mm > 0 (and be at most 1e4)");
  GH_CHECK_OPTION(kimg_per_tick > 0 && kimg_per_tick <= 1e6, "kimg_per_tick",
                  "must lie in (0, 1e6]");
  GH_CHECK_OPTION(snapshot_ticks >= 1, "snapshot_ticks", "must be at least 1");
  GH_CHECK_OPTION(grid_yaws >= 1, "grid_yaws", "must be at least 1");
  GH_CHECK_OPTION(eval_cameras >= 0 && baseline_subjects >= 1, "eval_cameras",
                  "must be >= 0 and baseline_subjects >= 1");
  GH_CHECK_OPTION(loader_threads >= 1 && prefetch_batches >= 1, "loader_threads",
                  "and prefetch_batches must be at least 1");
  GH_CHECK_OPTION(std::isfinite(data_cache_mb) && data_cache_mb >= 0, "data_cache_mb",
                  "must be a finite number of MB >= 0");
  ParseSeedList(grid_seeds, "grid_seeds");
  if (!eval_seeds.empty()) ParseSeedList(eval_seeds, "eval_seeds");
}

std::string FindTrainProfile(const std::string& name) {
  GH_CHECK_OPTION(!name.empty(), "profile", "is empty");
  if (fs::is_regular_file(name)) return name;
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("GH_CONFIG_DIR")) dirs.push_back(env);
  auto add_ancestors = [&](fs::path p) {
    for (; !p.empty(); p = p.parent_path()) {
      dirs.push_back(p / "configs");
      dirs.push_back(p / "share" / "3dgh" / "configs");
      if (p == p.parent_path()) break;
    }
  };
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) add_ancestors(exe.parent_path());
  add_ancestors(fs::current_path());
  for (const auto& d : dirs) {
    const fs::path candidate = d / "train" / (name + ".json");
    if (fs::is_regular_file(candidate)) return candidate.string();
  }
  throw OptionError("profile", "'" + name + "' not found: no train/" + name +
                                   ".json under $GH_CONFIG_DIR or a configs/ folder above the "
                                   "executable or the working directory (quick, cpu, paper ship "
                                   "in configs/train/)");
}

}  // namespace gh::model
