#include "stages/build_pca.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "geom/pca_figures.h"
#include "io/runrecord.h"

namespace gh::stages {

void BuildPcaOptions::Check() const {
  GH_CHECK_OPTION(!fits.empty(), "fits", "is required (folder of fitted .ply meshes)");
  GH_CHECK_OPTION(!out.empty(), "out", "is required (output folder)");
  GH_CHECK_OPTION(components >= 1 && components <= 4096, "components", "must be in [1, 4096]");
  GH_CHECK_OPTION(preview_size >= 32 && preview_size <= 1024, "preview_size",
                  "must be in [32, 1024]");
  GH_CHECK_OPTION(preview_components >= 0, "preview_components", "must be >= 0");
}

geom::HairPca BuildPca::Run(const BuildPcaOptions& options) {
  options.Check();
  LogHeading("build-pca");
  Timer timer;
  RequireDir(options.fits, "folder of fitted meshes");
  RequireWritableDir(options.out, "out");
  std::vector<fs::path> paths;
  RemoveStaleTemps(options.out);
  for (const auto& entry : fs::directory_iterator(options.fits)) {
    // A killed fit-hair's temporary (subject_3.ply.tmp123_4.ply) is not one more subject.
    if (entry.is_regular_file() && entry.path().extension() == ".ply" && !IsTempName(entry.path()))
      paths.push_back(entry.path());
  }
  std::sort(paths.begin(), paths.end());
  if (paths.size() < 2) {
    throw InputError(options.fits, "needs at least two fitted .ply meshes, found " +
                                       std::to_string(paths.size()));
  }
  std::vector<TriMesh> fits;
  std::vector<std::string> subjects;
  Progress progress("reading fits", static_cast<long>(paths.size()));
  for (const fs::path& path : paths) {
    fits.push_back(ReadMesh(path.string()));
    subjects.push_back(path.stem().string());
    progress.Step();
  }
  progress.Finish();
  const TriMesh tmpl = options.template_mesh.empty() ? fits[0] : ReadMesh(options.template_mesh);
  for (size_t i = 0; i < fits.size(); ++i) {
    if (fits[i].NumVertices() != tmpl.NumVertices() || fits[i].faces != tmpl.faces) {
      throw InputError(
          paths[i].string(),
          "topology differs from the template " +
              (options.template_mesh.empty() ? paths[0].string() : options.template_mesh) + " (" +
              std::to_string(fits[i].NumVertices()) + " vertices, " +
              std::to_string(fits[i].NumFaces()) + " faces vs " +
              std::to_string(tmpl.NumVertices()) + ", " + std::to_string(tmpl.NumFaces()) +
              "; same face order needed)");
    }
  }
  const int n = static_cast<int>(fits.size());
  const geom::HairPca pca = geom::ComputeHairPca(tmpl, fits, subjects, options.components);
  if (pca.num_valid_components < options.components) {
    LogWarn(
        "%d fits give at most %d components with data; components %d..%d are padding "
        "(zero vectors, zero variance), recorded in pca.json",
        n, pca.num_valid_components, pca.num_valid_components, options.components - 1);
  }
  double cumulative = 0.0;
  for (int k = 0; k < pca.num_valid_components; ++k) cumulative += pca.explained_variance_ratio[k];
  LogInfo(
      "%d fits, %d vertices: sigma %.5f world units, %d components explain %.2f%% of the variance",
      n, pca.NumVertices(), pca.sigma, pca.num_valid_components, 100.0 * cumulative);
  geom::WriteHairPca(options.out, pca);

  const fs::path out(options.out);
  WriteImage((out / "explained_variance.png").string(), geom::PcaExplainedVariancePlot(pca));
  WriteImage((out / "modes.png").string(),
             geom::PcaModesPicture(pca, options.preview_components, options.preview_size));
  io::WriteRunRecord(out, "build-pca", Json(options));
  LogInfo("wrote %s (pca.json, explained_variance.png, modes.png) in %s", options.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
  return pca;
}

}  // namespace gh::stages
