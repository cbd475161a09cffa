#include "io/viewer.h"

#include <cstdlib>
#include <system_error>

#include "base/error.h"
#include "base/json_array.h"
#include "base/log.h"
#include "io/formats.h"

namespace gh::io {

namespace {

fs::path ExecutableDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

bool IsBundle(const fs::path& dir) {
  std::error_code ec;
  return !dir.empty() && fs::is_regular_file(dir / "index.html", ec) &&
         fs::is_directory(dir / "assets", ec);
}

// A path relative to the page's folder, with forward slashes (it is a URL there).
std::string UrlFrom(const fs::path& page_dir, const fs::path& file) {
  return fs::relative(fs::absolute(file), fs::absolute(page_dir)).generic_string();
}

}  // namespace

fs::path FindViewerBundle(std::vector<fs::path>* searched) {
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("GH_VIEWER_BUNDLE"); env && *env) {
    candidates.emplace_back(env);
  }
  // Tools live in <build>/tools/, the page in <build>/viewer/dist/: found after the build moved.
  if (const fs::path exe_dir = ExecutableDir(); !exe_dir.empty()) {
    candidates.push_back(exe_dir.parent_path() / "viewer" / "dist");
  }
#ifdef GH_VIEWER_BUNDLE_DIR
  candidates.emplace_back(GH_VIEWER_BUNDLE_DIR);
#endif
  if (searched) *searched = candidates;
  for (const fs::path& dir : candidates) {
    if (IsBundle(dir)) return dir;
  }
  return {};
}

fs::path RequireViewerBundle() {
  std::vector<fs::path> searched;
  const fs::path bundle = FindViewerBundle(&searched);
  if (!bundle.empty()) return bundle;
  std::string where;
  for (const fs::path& dir : searched) where += (where.empty() ? "" : ", ") + dir.string();
  throw OptionError("viewer",
                    "needs the viewer page, which is not built (looked in " + where +
                        "): install Node.js and npm (scripts/install-deps.sh) and rebuild, "
                        "or set GH_VIEWER_BUNDLE to a built viewer/dist folder");
}

void WriteViewer(const fs::path& out_dir, const std::string& tool, const std::string& snapshot,
                 const Camera& home, const std::vector<ViewerHead>& heads) {
  const fs::path bundle = RequireViewerBundle();
  const fs::path page_dir = out_dir / "viewer";
  // Old hashed script files of an earlier copy would pile up: replace the assets wholesale.
  fs::remove_all(page_dir / "assets");
  fs::create_directories(page_dir);
  RemoveStaleTemps(page_dir);  // a killed run's heads.json
  std::error_code ec;
  fs::copy(bundle, page_dir, fs::copy_options::recursive | fs::copy_options::overwrite_existing,
           ec);
  if (ec)
    throw Error("cannot copy the viewer page " + bundle.string() + " to " + page_dir.string() +
                ": " + ec.message());
  Json manifest = MakeManifest(kViewerHeadsFormat);
  manifest["tool"] = tool;
  manifest["snapshot"] = fs::path(snapshot).filename().string();
  const CameraLabel label = ToLabel(home);
  manifest["camera"] = {
      {"world_from_cam", std::vector<float>(label.begin(), label.begin() + 16)},
      {"intrinsics", std::vector<float>(label.begin() + 16, label.end())},
      {"pivot", {0.0, 0.0, 0.0}},
      {"convention", "OpenCV camera (x right, y down, z forward), world +y up, normalised K"}};
  manifest["heads"] = JsonArrayOf(heads, [&](const ViewerHead& h) {
    return Json{{"title", h.title},
                {"face_seed", h.face_seed},
                {"hair_seed", h.hair_seed},
                {"omega", h.omega},
                {"all", UrlFrom(page_dir, h.all_ply)},
                {"face", UrlFrom(page_dir, h.face_ply)},
                {"hair", UrlFrom(page_dir, h.hair_ply)}};
  });
  WriteJsonAtomic(page_dir / "heads.json", manifest);
  LogInfo(
      "viewer: %s (%zu heads). To look: python3 -m http.server -d %s 8000, then open "
      "http://localhost:8000/viewer/",
      (page_dir / "index.html").c_str(), heads.size(), out_dir.c_str());
}

}  // namespace gh::io
