#pragma once
// `render`, `swap` and the evaluation metrics: what users do with a trained model.
#include <nlohmann/json.hpp>
#include <string>

#include "eval/metrics_options.h"

namespace gh {

// The view and output options, and (inherited) the evaluation's: out, trunc, cfg, device and the
// metrics' own (eval/metrics_options.h).
struct RenderOptions : MetricsOptions {
  std::string network;                   // snapshot .pt, or a run folder (its newest snapshot)
  std::string seeds = "0-3";             // seeds of z (numpy RandomState), e.g. 0-99,120
  std::string yaws = "0,45,90,135,180";  // degrees, 0 = frontal, views per seed
  int turntable = 0;                     // frames of a 360-degree turntable per seed (0 = none)
  double pitch = 0.0;                    // degrees, camera pitch of every view
  int res = 256;                         // pixels per side
  bool ply = false;                      // write 3DGS .ply files (all, hair, face) per seed
  bool mesh = false;                     // write the hair and face meshes (OBJ) per seed
  bool viewer = false;                   // write viewer/index.html showing the .ply (implies ply)
  bool normals = true;                   // render the hair-mesh normal map per view
  int threads = 2;                       // CPU threads
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RenderOptions, network, seeds, out, trunc, yaws,
                                                turntable, pitch, res, cfg, ply, mesh, normals,
                                                device, threads, metrics, data, num_samples,
                                                feature_net, id_net, eval_seeds, eval_cameras,
                                                metric_res, viewer)
void RunRender(const RenderOptions& options);

struct SwapOptions {
  std::string network;               // snapshot .pt, or a run folder (its newest snapshot)
  int face_seed = 0;                 // seed whose w_face (face) is kept
  int hair_seed = 1;                 // seed whose w_hair (hair geometry and appearance) is used
  std::string pairs;                 // file of "face_seed hair_seed" lines (batch mode; overrides)
  std::string cfg = "1";             // CFG factors omega, comma list (e.g. 0,0.5,1)
  std::string out = "out/swap";      // output folder
  double trunc = 0.7;                // truncation psi
  std::string yaws = "0,45,90,180";  // degrees, views of every result
  double pitch = 0.0;                // degrees
  int res = 256;                     // pixels per side
  std::string interpolate;     // "", "hair" or "face": lerp that latent from face_seed to hair_seed
  int steps = 5;               // images of an interpolation strip
  bool ply = false;            // write 3DGS .ply files of every swap
  bool viewer = false;         // write viewer/index.html; exports every row's .ply (implies ply)
  std::string device = "cpu";  // torch device: cpu, cuda or cuda:N (CUDA builds)
  int threads = 2;             // CPU threads
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SwapOptions, network, face_seed, hair_seed, pairs,
                                                cfg, out, trunc, yaws, pitch, res, interpolate,
                                                steps, ply, device, threads, viewer)
void RunSwap(const SwapOptions& options);

}  // namespace gh
