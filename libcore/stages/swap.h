#pragma once
// `swap`: hairstyle transfer with a trained generator: w_hair of one seed with w_face of another,
// at one or more CFG factors, optionally a latent interpolation strip; one folder per pair.
#include <string>

#include "base/options.h"
#include "stages/view_options.h"

namespace gh::stages {

#define GH_SWAP_OPTIONS(X)                                                                     \
  GH_VIEW_OPTIONS(X)                                                                           \
  X(int, face_seed, 0, "", "seed whose w_face (face) is kept")                                 \
  X(int, hair_seed, 1, "", "seed whose w_hair (hair geometry and appearance) is used")         \
  X(std::string, pairs, "", "", "file of 'face_seed hair_seed' lines (batch mode; overrides)") \
  X(std::string, cfg, "1", "", "CFG factors omega, comma list (e.g. 0,0.5,1)")                 \
  X(std::string, out, "out/swap", "", "output folder")                                         \
  X(std::string, yaws, "0,45,90,180", "deg", "views of every result")                          \
  X(std::string, interpolate, "", "", "hair or face: lerp that latent from face to hair seed") \
  X(int, steps, 5, "", "images of an interpolation strip")

GH_OPTIONS_STRUCT(SwapOptions, GH_SWAP_OPTIONS);

struct Swap {
  GH_STAGE(SwapOptions, "swap", "Hairstyle transfer with a trained 3DGH generator");
  static void Run(const Options& options);
};

}  // namespace gh::stages
