#include "stages/fit_hair.h"

#include <omp.h>
#include <torch/torch.h>

#include <cmath>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/torch_device.h"
#include "io/capture.h"
#include "io/formats.h"
#include "io/runrecord.h"

namespace gh::stages {

void FitHairOptions::Check() const {
  GH_CHECK_OPTION(!capture.empty(), "capture", "is required (the subject's capture folder)");
  GH_CHECK_OPTION(!template_mesh.empty(), "template_mesh", "is required (the hair template mesh)");
  GH_CHECK_OPTION(!out.empty(), "out", "is required (the fitted mesh path, .ply or .obj)");
  const std::string ext = fs::path(out).extension().string();
  GH_CHECK_OPTION(ext == ".ply" || ext == ".obj", "out",
                  "must end in .ply or .obj, got '" + out + "'");
  GH_CHECK_OPTION(iterations >= 0, "iterations", "must be >= 0");
  GH_CHECK_OPTION(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0, "device",
                  "must be cpu, cuda or cuda:N");
  GH_CHECK_OPTION(render_size >= 16 && render_size <= 4096, "render_size", "must be in [16, 4096]");
  GH_CHECK_OPTION(max_views >= 0, "max_views", "must be >= 0 (0 = all cameras)");
  GH_CHECK_OPTION(lr_jacobian > 0.0 && lr_jacobian <= 10.0, "lr_jacobian", "must lie in (0, 10]");
  GH_CHECK_OPTION(lr_translation >= 0.0 && std::isfinite(lr_translation), "lr_translation",
                  "must be >= 0");
  GH_CHECK_OPTION(identity_weight >= 0.0, "identity_weight", "must be >= 0");
  GH_CHECK_OPTION(normal_weight >= 0.0, "normal_weight", "must be >= 0");
  GH_CHECK_OPTION(flip_weight >= 0.0 && std::isfinite(flip_weight), "flip_weight", "must be >= 0");
  GH_CHECK_OPTION(flip_margin >= 0.0 && flip_margin <= 1.0, "flip_margin", "must be in [0, 1]");
  GH_CHECK_OPTION(smooth_weight >= 0.0 && std::isfinite(smooth_weight), "smooth_weight",
                  "must be >= 0");
  GH_CHECK_OPTION(threads >= 1, "threads", "must be >= 1");
  GH_CHECK_OPTION(overlay_views >= 0, "overlay_views", "must be >= 0");
  GH_CHECK_OPTION(log_every >= 1, "log_every", "must be >= 1");
}

geom::FitHairResult FitHair::Run(const FitHairOptions& options) {
  options.Check();
  ParseTorchDevice(options.device);  // a device this build cannot use is refused before the work
  LogHeading("fit-hair");
  Timer timer;
  // An impossible --out is found now, not after the whole fit; a killed run's temporaries go.
  const fs::path out(options.out);
  const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
  GH_CHECK_OPTION(!fs::is_directory(out), "out", "is a folder, expected a .ply or .obj path");
  RequireWritableDir(dir, "out");
  RemoveStaleTemps(dir);
  omp_set_num_threads(options.threads);
  torch::set_num_threads(options.threads);
  const io::Capture capture = io::ReadCapture(options.capture);
  const TriMesh tmpl = ReadMesh(options.template_mesh);
  const MeshTopology topology = AnalyseTopology(tmpl);
  if (topology.num_degenerate_faces > 0) {
    throw InputError(options.template_mesh,
                     std::to_string(topology.num_degenerate_faces) +
                         " degenerate faces: the Poisson solve needs proper triangles");
  }
  LogInfo("capture %s: %zu cameras %dx%d%s; template %d vertices, %d faces", capture.dir.c_str(),
          capture.cameras.size(), capture.width, capture.height,
          capture.has_head ? ", head occluder" : "", tmpl.NumVertices(), tmpl.NumFaces());
  geom::HairFitSettings settings;
  OptionsFromJson(Json(options), settings);
  geom::FitHairResult result;
  try {
    result = geom::FitHairToCapture(capture, tmpl, settings, options.device);
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + "; " + options.out + " was not written");
  }
  const double seconds = timer.Seconds();

  // Outputs: mesh, report, overlay (before on top, after below), run record.
  const std::string stem = out.stem().string();
  fs::create_directories(dir);
  WriteMesh(out.string(), result.fitted);
  Json report = io::MakeManifest(io::kHairFitReportFormat);
  report["capture"] = options.capture;
  report["template"] = options.template_mesh;
  report["template_topology_hash"] = TopologyHash(tmpl);
  report["mesh"] = out.filename().string();
  report["cameras"] = capture.camera_names;
  report["views_used"] = result.views_used;
  report["render_size"] = {result.render_width, result.render_height};
  report["iterations"] = options.iterations;
  report["loss_curve_l1"] = result.loss_curve;
  report["iou_before"] = result.iou_before;
  report["iou_after"] = result.iou_after;
  report["mean_iou_before"] = result.mean_iou_before;
  report["mean_iou_after"] = result.mean_iou_after;
  report["flipped_faces"] = result.flipped_faces;
  report["seconds"] = seconds;
  report["threads"] = options.threads;
  WriteJsonAtomic(dir / (stem + ".fit.json"), report);
  if (options.overlay_views > 0) {
    WriteImage((dir / (stem + ".overlay.png")).string(),
               geom::HairFitOverlay(capture, tmpl, result.fitted, options.overlay_views));
  }
  io::WriteRunRecord(dir, "fit-hair." + stem, Json(options));
  LogInfo("hair IoU %.4f -> %.4f over %zu views, %d flipped faces; wrote %s",
          result.mean_iou_before, result.mean_iou_after, capture.cameras.size(),
          result.flipped_faces, out.string().c_str());
  LogInfo("elapsed %s", FormatDuration(seconds).c_str());
  return result;
}

}  // namespace gh::stages
