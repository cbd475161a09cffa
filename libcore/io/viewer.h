#pragma once
// The viewer page of `render --viewer` and `swap --viewer`: the page bundle built from viewer/ (npm
// and Vite, at build time) copied to <out>/viewer/, with heads.json (io::kViewerHeadsFormat)
// listing the exported heads.
#include <cstdint>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"

namespace gh::io {

// One exported head: its face and hair seeds, the CFG factor it was synthesised with, and its
// gaussians_{all,face,hair}.ply files.
struct ViewerHead {
  std::string title;
  uint32_t face_seed = 0;
  uint32_t hair_seed = 0;
  double omega = 1.0;
  fs::path all_ply, face_ply, hair_ply;
};

// The folder of the built page (index.html and assets/): $GH_VIEWER_BUNDLE if set, else
// viewer/dist beside the tools' folder (<build>/viewer/dist), else the one this build made.
// Empty when none holds an index.html; `searched` gets the folders looked at.
fs::path FindViewerBundle(std::vector<fs::path>* searched = nullptr);
// Throws OptionError("viewer", ...) saying where it looked and how to build the page.
fs::path RequireViewerBundle();

// Copies the bundle to out_dir/viewer/ and writes heads.json there (ply paths relative to it);
// `home` is the frontal camera the page starts from. Logs how to open it.
void WriteViewer(const fs::path& out_dir, const std::string& tool, const std::string& snapshot,
                 const Camera& home, const std::vector<ViewerHead>& heads);

}  // namespace gh::io
