#pragma once
// Every file format that 3dgh-cpp writes and reads between stages, with its version: the one
// place a format's name and version are spelled. A writer stamps its manifest with
// MakeManifest(kFormat); a reader checks it with ReadManifest(path, kFormat), which accepts
// versions [oldest_read, version] and fails naming the path and the reason otherwise.
#include <string>

#include "base/fileio.h"

namespace gh::io {

struct FileFormat {
  const char* name;  // the manifest's "format"
  int version;       // what this build writes
  int oldest_read;   // the oldest version this build still reads
  const char* what;  // the file it describes (for --help texts and the README)
};

inline constexpr FileFormat kTemplatesFormat{"3dgh.templates", 1, 1,
                                             "templates/manifest.json (face.obj, hair.obj)"};
inline constexpr FileFormat kCaptureFormat{
    "3dgh.capture", 1, 1, "capture subject manifest.json (cameras.krt, seg/, head.obj)"};
inline constexpr FileFormat kCaptureSetFormat{"3dgh.capture_set", 1, 1,
                                              "capture folder manifest.json (its subjects)"};
inline constexpr FileFormat kDatasetFormat{
    "3dgh.dataset", 1, 1, "data set manifest.json (EG3D dataset.json, images/, masks/, segs/)"};
inline constexpr FileFormat kHairFitReportFormat{"3dgh.hair_fit_report", 1, 1,
                                                 "fit-hair report <fit>.fit.json"};
inline constexpr FileFormat kHairPcaFormat{"3dgh.hair_pca", 1, 1,
                                           "PCA folder pca.json (mean.npy, components.npy)"};
inline constexpr FileFormat kSnapshotFormat{"3dgh.snapshot", 1, 1,
                                            "network-snapshot-<kimg>.pt (TorchScript archive)"};
inline constexpr FileFormat kViewerHeadsFormat{"3dgh.viewer_heads", 1, 1,
                                               "viewer/heads.json (the page's heads)"};
inline constexpr FileFormat kRunRecordFormat{"3dgh.run", 1, 1,
                                             "<tool>.run.json (options, version, command line)"};
inline constexpr FileFormat kFidelityViewsFormat{
    "3dgh.fidelity_views", 1, 1, "render's fidelity_views.json (each held-out view's figures)"};

inline constexpr FileFormat kAllFormats[] = {
    kTemplatesFormat, kCaptureFormat,  kCaptureSetFormat,  kDatasetFormat,   kHairFitReportFormat,
    kHairPcaFormat,   kSnapshotFormat, kViewerHeadsFormat, kRunRecordFormat, kFidelityViewsFormat};

// {"format": name, "version": version}: the top of a manifest.
Json MakeManifest(const FileFormat& format);
// Reads a manifest and checks its format and version; InputError naming the path otherwise.
Json ReadManifest(const fs::path& path, const FileFormat& format);
// The same checks on a manifest already parsed (e.g. one stored inside an archive).
void CheckManifest(const Json& manifest, const FileFormat& format, const std::string& source);

}  // namespace gh::io
