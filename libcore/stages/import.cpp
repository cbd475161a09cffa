#include "stages/import.h"

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "io/import.h"
#include "io/runrecord.h"

namespace gh::stages {

void ImportOptions::Check() const {
  GH_CHECK_OPTION(!images.empty(), "images", "must name the folder of the images");
  GH_CHECK_OPTION(!labels.empty(), "labels", "must name the EG3D dataset.json");
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(!fs::exists(out), "out", "already exists: " + out);
  GH_CHECK_OPTION(latents.empty() != seeds.empty(), latents.empty() ? "seeds" : "latents",
                  "give exactly one of --latents FILE and --seeds LIST");
  GH_CHECK_OPTION(!masks.empty() || !segs.empty(), "masks",
                  "or --segs is needed (renders may have a background; the mask tells the head)");
  if (!seeds.empty()) ParseSeedList(seeds, "seeds");
}

void Import::Run(const ImportOptions& o) {
  o.Check();
  LogHeading("make-dataset import");
  Timer timer;
  RequireWritableDir(fs::path(o.out).parent_path(), "out");
  const io::ImportSummary imported =
      io::ImportRenders({o.images, o.labels, o.masks, o.segs, o.latents, o.seeds}, o.out,
                        [&](const fs::path& staging) {
                          io::WriteRunRecord(staging, "make-dataset-import", Json(o));
                        });
  LogInfo("imported %ld images (%d latents, %d views each) into %s in %s", imported.images,
          imported.latents, imported.views, o.out.c_str(), FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
