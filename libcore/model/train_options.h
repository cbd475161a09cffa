#pragma once
// The options of `train` (one run folder's training_options.json) and the training profiles.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/fileio.h"
#include "base/options.h"

namespace gh::model {

// Inputs and outputs.
#define GH_TRAIN_IO_OPTIONS(X)                                                                   \
  X(std::string, data, "", "",                                                                   \
    "dataset folder (dataset.json, images/, masks/, segs/, latents.npy)")                        \
  X(std::string, templates, "", "", "templates folder (face.obj, hair.obj, manifest.json)")      \
  X(std::string, pca, "", "", "hair PCA folder (pca.json + .npy)")                               \
  X(std::string, out, "", "", "run folder (created; must hold no snapshot unless resume)")       \
  X(std::string, profile, "", "", "name of the profile these options came from (recorded only)") \
  X(std::vector<std::string>, deviations, {}, "",                                                \
    "a profile's departures from the paper, with reasons")                                       \
  X(bool, resume, false, "", "continue from the newest network-snapshot-*.pt in `out`")          \
  X(std::string, device, "cpu", "", "torch device: cpu, cuda or cuda:N (CUDA builds)")           \
  X(int, threads, 2, "", "CPU threads for torch and the splatting kernels")                      \
  X(int, seed, 0, "", "seed of initialisation, batches, noise, pose swapping, CFG drop")

// Generator architecture (see GeneratorConfig).
#define GH_TRAIN_GENERATOR_OPTIONS(X)                                                              \
  X(int, z_dim, 512, "", "latent dimensions the mapping reads: the first z_dim of the 512")        \
  X(int, w_dim, 512, "", "dimensions of each of w_hair and w_face")                                \
  X(int, mapping_layers, 2, "", "FC layers of the mapping network")                                \
  X(double, mapping_lr_mult, 0.01, "", "learning-rate multiplier of the mapping (StyleGAN: 0.01)") \
  X(int, texture_res, 256, "", "texels per side of the hair and face textures")                    \
  X(int, g_channel_base, 32768, "", "synthesis channels at res r: min(base / r, max)")             \
  X(int, g_channel_max, 512, "", "synthesis channel cap")                                          \
  X(bool, use_noise, true, "", "noise inputs in the synthesis layers")                             \
  X(bool, texture_bias, false, "", "learned per-texel texture added to G_face / G_hair output")    \
  X(int, attention_tokens, 16, "", "tokens w_face is split into for the cross-attention")          \
  X(int, attention_heads, 4, "", "heads of the cross-attention")                                   \
  X(double, face_offset_clamp_mm, 40.0, "mm", "bound of the face Gaussians' offsets")              \
  X(double, hair_offset_clamp_mm, 20.0, "mm", "bound of the hair Gaussians' offsets")              \
  X(double, scale_cap_mm, 10.0, "mm", "largest scale the activation produces")                     \
  X(double, scale_init_mm, 0.0, "mm", "initial scale; 0 = 0.7 x the local texel spacing")          \
  X(double, scale_init_normal_ratio, 1.0, "",                                                      \
    "initial scale along the surface normal / tangent scale")

// Discriminator.
#define GH_TRAIN_DISCRIMINATOR_OPTIONS(X)                                                  \
  X(int, image_res, 512, "", "pixels per side of rendered and teacher images")             \
  X(int, d_channel_base, 32768, "", "discriminator channels at res r: min(base / r, max)") \
  X(int, d_channel_max, 512, "", "discriminator channel cap")                              \
  X(int, d_cmap_dim, 512, "", "dimensions of the camera projection embedding")             \
  X(int, d_mapping_layers, 8, "", "FC layers of the discriminator's camera mapping")       \
  X(int, mbstd_group, 4, "", "minibatch-std group size")

// Optimisation.
#define GH_TRAIN_OPTIMISATION_OPTIONS(X)                                                 \
  X(int, batch, 32, "", "images per step")                                               \
  X(double, total_kimg, 25000.0, "kimg", "thousands of images to train on")              \
  X(double, g_lr, 0.0025, "", "generator Adam learning rate")                            \
  X(double, d_lr, 0.002, "", "discriminator Adam learning rate")                         \
  X(double, adam_beta1, 0.0, "", "Adam beta1")                                           \
  X(double, adam_beta2, 0.99, "", "Adam beta2")                                          \
  X(double, r1_gamma, 1.0, "", "R1 weight on RGB and mask (gamma / 2 * |grad|^2)")       \
  X(int, r1_interval, 16, "", "lazy R1: every this many D steps")                        \
  X(double, ema_kimg, -1.0, "kimg", "EMA half-life in kimg; < 0 = batch * 10 / 32")      \
  X(double, ema_rampup, 0.05, "", "EMA half-life ramp-up (fraction of the images seen)") \
  X(double, blur_init_sigma, 10.0, "px", "initial blur of the D inputs")                 \
  X(double, blur_fade_kimg, 200.0, "kimg", "kimg over which the blur fades to 0")        \
  X(double, gpc_prob, 0.8, "", "generator pose conditioning: camera swap probability")   \
  X(double, gpc_ramp_kimg, 1000.0, "kimg",                                               \
    "kimg over which the swap probability falls from 1 to gpc_prob")                     \
  X(double, face_drop_prob, 0.1, "", "CFG training: w_face replaced by zeros in G_hair") \
  X(bool, adversarial, true, "", "train with the discriminator (false: reconstruction only)")

// Loss weights (paper eq. 7) and the scale range.
#define GH_TRAIN_LOSS_OPTIONS(X)                                                               \
  X(double, lambda_adv, 1.0, "", "non-saturating adversarial loss")                            \
  X(double, lambda_rgb, 10.0, "", "L1 RGB against the teacher image of the same z and camera") \
  X(double, lambda_mask, 10.0, "", "L1 mask")                                                  \
  X(double, lambda_seg, 1.0, "", "cross-entropy of the rendered segmentation")                 \
  X(double, lambda_seg_mesh, 100.0, "", "L1 of the mesh label render (2 hair / 1 face / 0)")   \
  X(double, lambda_pos, 0.1, "", "offset norm (mm)")                                           \
  X(double, lambda_scale, 1.0, "", "scale range penalty")                                      \
  X(double, lambda_uv, 1.0, "", "uv total variation")                                          \
  X(double, scale_min_mm, 0.2, "mm", "s_min of the scale penalty")                             \
  X(double, scale_max_mm, 5.0, "mm", "s_max of the scale penalty")

// Run folder.
#define GH_TRAIN_RUN_OPTIONS(X)                                                                 \
  X(double, kimg_per_tick, 4.0, "kimg", "kimg between stats lines")                             \
  X(int, snapshot_ticks, 50, "", "ticks between snapshots, grids and metrics (and at the end)") \
  X(std::string, grid_seeds, "0-3", "", "seeds of the fakes grids (rows)")                      \
  X(int, grid_yaws, 5, "", "views per seed over yaw 0..180 degrees")                            \
  X(std::string, eval_seeds, "1000000-1000007", "", "held-out subjects of the fidelity metric") \
  X(int, eval_cameras, 4, "", "held-out cameras per subject (fixed pose-sampler draw)")         \
  X(int, baseline_subjects, 16, "", "teacher subjects averaged per camera for the baseline")    \
  X(int, loader_threads, 2, "", "background threads decoding and batching images")              \
  X(int, prefetch_batches, 3, "", "batches decoded ahead of the training loop")                 \
  X(double, data_cache_mb, 4096, "MB", "decoded training images kept in memory (17 bytes/pixel)")

#define GH_TRAIN_OPTIONS(X)         \
  GH_TRAIN_IO_OPTIONS(X)            \
  GH_TRAIN_GENERATOR_OPTIONS(X)     \
  GH_TRAIN_DISCRIMINATOR_OPTIONS(X) \
  GH_TRAIN_OPTIMISATION_OPTIONS(X)  \
  GH_TRAIN_LOSS_OPTIONS(X)          \
  GH_TRAIN_RUN_OPTIONS(X)

GH_OPTIONS_STRUCT(TrainOptions, GH_TRAIN_OPTIONS);
// Finds the config file of a training profile: `name` itself when it is a file, else
// <dir>/train/<name>.json for dir in $GH_CONFIG_DIR, then configs/ and share/3dgh/configs/ in the
// ancestors of the executable's folder and of the working directory. OptionError when not found.
std::string FindTrainProfile(const std::string& name);

}  // namespace gh::model
