#include "io/import.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "base/camera.h"
#include "base/error.h"
#include "base/image.h"
#include "base/log.h"
#include "base/npy.h"
#include "base/rng.h"
#include "io/dataset.h"
#include "io/staging_dir.h"

namespace gh::io {
namespace {

struct ImportItem {
  std::string name;  // as in dataset.json
  CameraLabel label;
  std::string image_path, mask_path, seg_path;
};

// The companion of image `name` in `dir`: the same relative name, or the same file name, each also
// with the extension .png.
std::string CompanionPath(const std::string& dir, const std::string& name,
                          const std::string& what) {
  const fs::path rel(name);
  for (const fs::path& candidate : {rel, rel.filename()}) {
    fs::path p = fs::path(dir) / candidate;
    if (fs::is_regular_file(p)) return p.string();
    p.replace_extension(".png");
    if (fs::is_regular_file(p)) return p.string();
  }
  throw InputError((fs::path(dir) / name).string(), what + " is missing");
}

LabelImage ReadMask(const std::string& path) {
  const Image m = ReadImage(path);
  LabelImage out(m.width, m.height);
  for (int i = 0; i < m.height; ++i) {
    for (int j = 0; j < m.width; ++j) {
      out.at(i, j) =
          static_cast<uint8_t>(std::lround(255.0f * std::clamp(m.at(i, j, 0), 0.0f, 1.0f)));
    }
  }
  return out;
}

LabelImage ReadSeg(const std::string& path) {
  const LabelImage seg = ReadLabelImage(path);
  for (int i = 0; i < seg.height; ++i) {
    for (int j = 0; j < seg.width; ++j) {
      if (seg.at(i, j) > 2) {
        throw InputError(path, "segmentation value " + std::to_string(seg.at(i, j)) + " at row " +
                                   std::to_string(i) + ", column " + std::to_string(j) +
                                   " is outside {0, 1, 2}");
      }
    }
  }
  return seg;
}

void CheckSize(const std::string& path, int w, int h, int width, int height,
               const std::string& against) {
  if (w != width || h != height) {
    throw InputError(path, "size " + std::to_string(w) + "x" + std::to_string(h) +
                               " differs from " + std::to_string(width) + "x" +
                               std::to_string(height) + " of " + against);
  }
}

struct ImportLatents {
  std::vector<float> values;    // num x 512
  std::vector<uint32_t> seeds;  // empty when the latents came from a file
  int num = 0;
};

std::vector<ImportItem> ReadImportLabels(const ImportSources& o) {
  const Json labels_json = ReadLabelsJson(o.labels);
  if (!labels_json.is_object() || !labels_json.contains("labels") ||
      !labels_json["labels"].is_array()) {
    throw InputError(o.labels, "not an EG3D dataset.json (no 'labels' list)");
  }
  std::vector<ImportItem> items;
  std::set<std::string> seen_names;
  for (size_t i = 0; i < labels_json["labels"].size(); ++i) {
    const Json& entry = labels_json["labels"][i];
    if (!entry.is_array() || entry.size() != 2 || !entry[0].is_string()) {
      throw InputError(o.labels, "label " + std::to_string(i) + " is not [name, [25 numbers]]");
    }
    ImportItem item;
    item.name = entry[0].get<std::string>();
    // A name is a relative path inside --images, each at most once.
    const fs::path normal = fs::path(item.name).lexically_normal();
    if (item.name.empty() || normal.is_absolute() || normal.empty() || *normal.begin() == "..") {
      throw InputError(o.labels, "label " + std::to_string(i) + ": image name '" + item.name +
                                     "' is not a relative path inside --images");
    }
    if (!seen_names.insert(normal.string()).second) {
      throw InputError(o.labels, "label " + std::to_string(i) + ": image name '" + item.name +
                                     "' appears twice");
    }
    item.label =
        ParseEg3dLabel(entry[1], o.labels, "label " + std::to_string(i) + " (" + item.name + ")");
    items.push_back(item);
  }
  if (items.empty()) throw InputError(o.labels, "holds no labels");
  return items;
}

ImportLatents ReadImportLatents(const ImportSources& o) {
  ImportLatents l;
  std::vector<float>& latents = l.values;
  std::vector<uint32_t>& seeds = l.seeds;
  int& num_latents = l.num;
  const std::string latent_source = o.latents.empty() ? "--seeds " + o.seeds : o.latents;
  if (!o.latents.empty()) {
    const NpyArray a = ReadNpy(o.latents);
    if (a.shape.size() != 2 || a.shape[1] != kLatentDim) {
      throw InputError(o.latents, "expected an N x 512 array of latents");
    }
    num_latents = static_cast<int>(a.shape[0]);
    latents = a.AsFloat();
    for (float v : latents) {
      if (!std::isfinite(v)) throw InputError(o.latents, "holds a non-finite latent value");
    }
  } else {
    seeds = ParseSeedList(o.seeds, "seeds");
    num_latents = static_cast<int>(seeds.size());
    for (uint32_t s : seeds) {
      for (double v : LatentFromSeed(s)) latents.push_back(static_cast<float>(v));
    }
  }
  return l;
}

// Reads every file once before anything is written; returns the image size (square).
int ValidateImportFiles(const ImportSources& o, std::vector<ImportItem>& items) {
  int width = 0, height = 0;
  Progress progress("validate", static_cast<long>(items.size()));
  for (ImportItem& item : items) {
    item.image_path = (fs::path(o.images) / item.name).string();
    RequireFile(item.image_path, "image");
    const Image img = ReadImage(item.image_path);
    if (img.channels < 3) throw InputError(item.image_path, "is not an RGB image");
    if (width == 0) {
      width = img.width;
      height = img.height;
      if (width != height) throw InputError(item.image_path, "is not square (EG3D datasets are)");
    }
    CheckSize(item.image_path, img.width, img.height, width, height, items.front().image_path);
    if (!o.masks.empty()) {
      item.mask_path = CompanionPath(o.masks, item.name, "mask");
      const LabelImage m = ReadMask(item.mask_path);
      CheckSize(item.mask_path, m.width, m.height, img.width, img.height, item.image_path);
    }
    if (!o.segs.empty()) {
      item.seg_path = CompanionPath(o.segs, item.name, "segmentation");
      const LabelImage s = ReadSeg(item.seg_path);
      CheckSize(item.seg_path, s.width, s.height, img.width, img.height, item.image_path);
    }
    progress.Step();
  }
  return width;
}

}  // namespace

ImportSummary ImportRenders(const ImportSources& o, const std::string& out,
                            const std::function<void(const fs::path&)>& finish) {
  RequireDir(o.images, "images folder");
  if (!o.masks.empty()) RequireDir(o.masks, "masks folder");
  if (!o.segs.empty()) RequireDir(o.segs, "segmentations folder");
  std::vector<ImportItem> items = ReadImportLabels(o);
  const ImportLatents l = ReadImportLatents(o);
  const std::vector<float>& latents = l.values;
  const std::vector<uint32_t>& seeds = l.seeds;
  const int num_latents = l.num;
  const std::string latent_source = o.latents.empty() ? "--seeds " + o.seeds : o.latents;
  if (num_latents == 0 || items.size() % num_latents != 0) {
    throw InputError(latent_source, std::to_string(num_latents) + " latents do not match the " +
                                        std::to_string(items.size()) + " labels of " + o.labels +
                                        " (it must hold the same number of views per latent)");
  }
  const int views = static_cast<int>(items.size()) / num_latents;
  const int width = ValidateImportFiles(o, items);
  StagingDir staging(out);
  const fs::path tmp = staging.path();
  const bool has_segs = !o.segs.empty();
  for (const char* sub : {"images", "masks", "segs"}) {
    if (std::string(sub) != "segs" || has_segs) fs::create_directories(tmp / sub);
  }
  std::vector<DatasetEntry> entries;
  Progress progress("import", static_cast<long>(items.size()));
  for (size_t k = 0; k < items.size(); ++k) {
    const ImportItem& item = items[k];
    const Image img = ReadImage(item.image_path);
    LabelImage seg;
    if (has_segs) seg = ReadSeg(item.seg_path);
    LabelImage mask;
    if (!o.masks.empty()) {
      mask = ReadMask(item.mask_path);
    } else {
      mask = LabelImage(seg.width, seg.height);
      for (size_t p = 0; p < seg.data.size(); ++p) mask.data[p] = seg.data[p] > 0 ? 255 : 0;
    }
    Image rgb(img.width, img.height, 3);
    for (int i = 0; i < img.height; ++i) {
      for (int j = 0; j < img.width; ++j) {
        const float a = mask.at(i, j) / 255.0f;
        for (int c = 0; c < 3; ++c) rgb.at(i, j, c) = img.at(i, j, c) * a + (1.0f - a);
      }
    }
    DatasetEntry e;
    e.image = DatasetImageName(static_cast<long>(k));
    e.label = item.label;
    e.latent_row = static_cast<int>(k) / views;
    e.seed = seeds.empty() ? 0u : seeds[e.latent_row];
    YawPitchDeg(FromLabel(item.label), &e.yaw_deg, &e.pitch_deg);
    const std::string file = fs::path(e.image).filename().string();
    WriteImage((tmp / e.image).string(), rgb);
    WriteLabelImage((tmp / "masks" / file).string(), mask);
    if (has_segs) WriteLabelImage((tmp / "segs" / file).string(), seg);
    entries.push_back(e);
    progress.Step();
  }
  progress.Finish();
  WriteNpy((tmp / "latents.npy").string(), MakeNpy(latents, {num_latents, kLatentDim}));
  WriteJsonAtomic(tmp / "dataset.json", Eg3dLabelsJson(entries));
  Json teacher{{"name", "import"},
               {"images", o.images},
               {"labels", o.labels},
               {"latents", o.latents.empty() ? Json() : Json(o.latents)},
               {"seeds", o.seeds.empty() ? Json() : Json(o.seeds)},
               {"views", views},
               {"background", "white, composited with the mask"}};
  Json subjects = Json::array();
  for (int i = 0; i < num_latents; ++i) {
    subjects.push_back({{"seed", seeds.empty() ? Json() : Json(seeds[i])}});
  }
  WriteJsonAtomic(tmp / "manifest.json",
                  MakeDatasetManifest(width, teacher, DatasetShardJson(0, 1, 0, num_latents),
                                      entries, num_latents, subjects, true, has_segs));
  if (finish) finish(tmp);
  staging.Publish();
  return ImportSummary{static_cast<long>(entries.size()), num_latents, views};
}

}  // namespace gh::io
