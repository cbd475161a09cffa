#pragma once
// Renders made elsewhere (e.g. PanoHead with known seeds) as a data set of our layout: validated
// file by file before anything is written, RGB composited onto white with the mask (without masks
// the mask is seg > 0). The labels in dataset.json are grouped by subject in latent order, the
// same number per subject.
#include <functional>
#include <string>

#include "base/fileio.h"

namespace gh::io {

struct ImportSources {
  std::string images;   // folder the names in dataset.json are relative to
  std::string labels;   // EG3D dataset.json with the camera labels
  std::string masks;    // folder of masks (same names; 8-bit, 255 = head); optional
  std::string segs;     // folder of 0/1/2 segmentations (same names); optional
  std::string latents;  // .npy of N x 512 latents; or `seeds`
  std::string seeds;    // seed list ("0-99,120") whose latents are RandomState(seed).randn(512)
};

struct ImportSummary {
  long images = 0;
  int latents = 0;
  int views = 0;  // per latent
};

// InputError naming the file and the reason on anything invalid; `out` is written as one folder,
// `finish(staging)` adding the caller's files (its run record) before the swap.
ImportSummary ImportRenders(const ImportSources& sources, const std::string& out,
                            const std::function<void(const fs::path&)>& finish);

}  // namespace gh::io
