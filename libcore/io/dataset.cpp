#include "io/dataset.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "base/error.h"
#include "base/json_array.h"
#include "base/npy.h"
#include "base/rng.h"
#include "io/formats.h"

namespace gh::io {

std::string Dataset::ImagePath(const DatasetEntry& e) const {
  return (fs::path(root) / e.image).string();
}
std::string Dataset::MaskPath(const DatasetEntry& e) const {
  return (fs::path(root) / "masks" / fs::path(e.image).filename()).string();
}
std::string Dataset::SegPath(const DatasetEntry& e) const {
  return (fs::path(root) / "segs" / fs::path(e.image).filename()).string();
}

std::string DatasetImageName(long index) {
  char name[64];
  std::snprintf(name, sizeof(name), "images/%06ld.png", index);
  return name;
}

namespace {
// A float as the shortest decimal with 9 significant digits (round-trips to the same float).
double Printable(float v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.9g", static_cast<double>(v));
  return std::strtod(text, nullptr);
}
}  // namespace

Json Eg3dLabelsJson(const std::vector<DatasetEntry>& entries) {
  return Json{{"labels", JsonArrayOf(entries, [](const DatasetEntry& e) {
                 return Json::array({e.image, JsonArrayOf(e.label, Printable)});
               })}};
}

CameraLabel ParseEg3dLabel(const Json& value, const std::string& source, const std::string& what) {
  if (!value.is_array() || value.size() != 25) {
    throw InputError(source, what + ": the camera label is not 25 numbers (" +
                                 std::to_string(value.is_array() ? value.size() : 0) + " values)");
  }
  CameraLabel label;
  for (int i = 0; i < 25; ++i) {
    if (!value[i].is_number()) {
      throw InputError(source,
                       what + ": camera label value " + std::to_string(i) + " is not a number");
    }
    const double v = value[i].get<double>();
    if (!std::isfinite(v)) {
      throw InputError(source,
                       what + ": camera label value " + std::to_string(i) + " is not finite");
    }
    label[i] = static_cast<float>(v);
  }
  try {
    FromLabel(label);
  } catch (const Error& e) {
    throw InputError(source, what + ": bad camera label (" + e.what() + ")");
  }
  return label;
}

Json ReadLabelsJson(const std::string& path) {
  const std::string text = ReadText(path);
  try {
    return Json::parse(text);
  } catch (const Json::exception& e) {
    throw InputError(path, std::string("not valid JSON (") + e.what() + ")");
  }
}

Json MakeDatasetManifest(int resolution, const Json& teacher, const Json& shard,
                         const std::vector<DatasetEntry>& entries, int num_latents,
                         const Json& subjects, bool has_masks, bool has_segs) {
  Json m = MakeManifest(kDatasetFormat);
  m["resolution"] = resolution;
  m["num_images"] = entries.size();
  m["num_latents"] = num_latents;
  m["latent_dim"] = kLatentDim;
  m["has_masks"] = has_masks;
  m["has_segs"] = has_segs;
  m["teacher"] = teacher;
  m["shard"] = shard;
  m["subjects"] = subjects;
  m["entries"] = JsonArrayOf(entries, [](const DatasetEntry& e) {
    return Json{{"image", e.image},
                {"latent_row", e.latent_row},
                {"seed", e.seed},
                {"yaw_deg", e.yaw_deg},
                {"pitch_deg", e.pitch_deg}};
  });
  return m;
}

Dataset ReadDataset(const std::string& dir) {
  Dataset d;
  d.root = dir;
  RequireDir(dir, "dataset folder");
  const fs::path manifest_path = fs::path(dir) / "manifest.json";
  d.manifest = ReadManifest(manifest_path, kDatasetFormat);
  d.resolution = JsonGet<int>(d.manifest, "resolution", manifest_path);
  d.num_latents = JsonGet<int>(d.manifest, "num_latents", manifest_path);
  d.has_masks = JsonGet<bool>(d.manifest, "has_masks", manifest_path);
  d.has_segs = JsonGet<bool>(d.manifest, "has_segs", manifest_path);
  if (d.resolution <= 0) throw InputError(manifest_path.string(), "resolution is not positive");
  const Json entries = JsonGet<Json>(d.manifest, "entries", manifest_path);
  if (!entries.is_array()) throw InputError(manifest_path.string(), "'entries' is not a list");

  const fs::path labels_path = fs::path(dir) / "dataset.json";
  const Json labels_json = ReadLabelsJson(labels_path.string());
  if (!labels_json.is_object() || !labels_json.contains("labels") ||
      !labels_json["labels"].is_array()) {
    throw InputError(labels_path.string(), "not an EG3D dataset.json (no 'labels' list)");
  }
  const Json& labels = labels_json["labels"];
  if (labels.size() != entries.size()) {
    throw InputError(labels_path.string(), std::to_string(labels.size()) +
                                               " labels but the manifest has " +
                                               std::to_string(entries.size()) + " entries");
  }
  for (size_t i = 0; i < labels.size(); ++i) {
    const Json& item = labels[i];
    if (!item.is_array() || item.size() != 2 || !item[0].is_string()) {
      throw InputError(labels_path.string(),
                       "label " + std::to_string(i) + " is not [name, [25 numbers]]");
    }
    DatasetEntry e;
    e.image = item[0].get<std::string>();
    e.label = ParseEg3dLabel(item[1], labels_path.string(), e.image);
    const Json& me = entries[i];
    const std::string what = "entry " + std::to_string(i);
    if (!me.is_object()) throw InputError(manifest_path.string(), what + " is not an object");
    if (JsonGet<std::string>(me, "image", manifest_path) != e.image) {
      throw InputError(manifest_path.string(), what + " names " + me["image"].dump() +
                                                   " but dataset.json names " + e.image);
    }
    e.latent_row = JsonGet<int>(me, "latent_row", manifest_path);
    e.seed = JsonGet<uint32_t>(me, "seed", manifest_path);
    e.yaw_deg = JsonGet<double>(me, "yaw_deg", manifest_path);
    e.pitch_deg = JsonGet<double>(me, "pitch_deg", manifest_path);
    if (e.latent_row < 0 || e.latent_row >= d.num_latents) {
      throw InputError(manifest_path.string(), what + ": latent row " +
                                                   std::to_string(e.latent_row) + " outside [0, " +
                                                   std::to_string(d.num_latents) + ")");
    }
    d.entries.push_back(e);
  }
  for (const DatasetEntry& e : d.entries) {
    RequireFile(d.ImagePath(e), "dataset image");
    if (d.has_masks) RequireFile(d.MaskPath(e), "dataset mask");
    if (d.has_segs) RequireFile(d.SegPath(e), "dataset segmentation");
  }
  const fs::path latents_path = fs::path(dir) / "latents.npy";
  const NpyArray latents = ReadNpy(latents_path.string());
  if (latents.shape.size() != 2 || latents.shape[0] != d.num_latents ||
      latents.shape[1] != kLatentDim) {
    std::string shape;
    for (int64_t s : latents.shape) shape += (shape.empty() ? "" : " x ") + std::to_string(s);
    throw InputError(latents_path.string(), "shape " + shape + ", expected " +
                                                std::to_string(d.num_latents) + " x " +
                                                std::to_string(kLatentDim));
  }
  d.latents = latents.AsFloat();
  for (float v : d.latents) {
    if (!std::isfinite(v)) throw InputError(latents_path.string(), "holds a non-finite value");
  }
  return d;
}

Json DatasetShardJson(int index, int count, int first, int num) {
  return Json{{"index", index}, {"count", count}, {"first_subject", first}, {"num_subjects", num}};
}

}  // namespace gh::io
