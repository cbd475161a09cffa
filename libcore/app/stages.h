#pragma once
// `render`, `swap` and the evaluation metrics: what users do with a trained model.
#include <nlohmann/json.hpp>
#include <string>

namespace gh {

struct RenderOptions {
  std::string network;                   // snapshot .pt, or a run folder (its newest snapshot)
  std::string seeds = "0-3";             // seeds of z (numpy RandomState), e.g. 0-99,120
  std::string out = "out/render";        // output folder
  double trunc = 0.7;                    // truncation psi toward the mean w (1 = none)
  std::string yaws = "0,45,90,135,180";  // degrees, 0 = frontal, views per seed
  int turntable = 0;                     // frames of a 360-degree turntable per seed (0 = none)
  double pitch = 0.0;                    // degrees, camera pitch of every view
  int res = 256;                         // pixels per side
  double cfg = 1.0;                      // CFG factor omega of the hair branch (1 = conditional)
  bool ply = false;                      // write 3DGS .ply files (all, hair, face) per seed
  bool mesh = false;                     // write the hair and face meshes (OBJ) per seed
  bool viewer = false;                   // write viewer/index.html showing the .ply (implies ply)
  bool normals = true;                   // render the hair-mesh normal map per view
  std::string device = "cpu";            // torch device: cpu, cuda or cuda:N (CUDA builds)
  int threads = 2;                       // CPU threads
  // Evaluation (nothing is evaluated unless `metrics` names something).
  std::string metrics;      // comma list of fid (all/front/back), fid_swap, fidelity, id
  std::string data;         // teacher data set for FID reals ("" = render the teacher)
  int num_samples = 500;    // generated and real images per distribution metric
  std::string feature_net;  // TorchScript feature network (Inception for FID); "" = built-in
  std::string id_net;       // TorchScript face-recognition network for `id`
  std::string eval_seeds = "1000000-1000015";  // held-out subjects of `fidelity`
  int eval_cameras = 4;                        // cameras per held-out subject (360-degree sampler)
  int metric_res = 128;                        // pixels per side of the images the metrics see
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
