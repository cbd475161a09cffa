#pragma once
// The GAN's training set (conventions.md, "Dataset"): EG3D's dataset.json, images/, masks/, segs/
// with the same file names NNNNNN.png, latents.npy (N x 512 float32) and manifest.json
// (io::kDatasetFormat: resolution, teacher and its parameters, one entry per image).
#include <cstdint>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"

namespace gh::io {

struct DatasetEntry {
  std::string image;   // "images/NNNNNN.png", relative to the dataset root
  CameraLabel label;   // 25 floats (world_from_cam row-major, then normalised intrinsics)
  int latent_row = 0;  // row of latents.npy
  uint32_t seed = 0;   // seed of the latent (numpy RandomState(seed).randn(512))
  double yaw_deg = 0.0, pitch_deg = 0.0;
};

struct Dataset {
  std::string root;
  int resolution = 0;
  std::vector<DatasetEntry> entries;
  std::vector<float> latents;  // num_latents x 512, row-major
  int num_latents = 0;
  bool has_masks = true;
  bool has_segs = true;
  Json manifest;  // the whole manifest.json

  // Paths of an entry's files.
  std::string ImagePath(const DatasetEntry& e) const;
  std::string MaskPath(const DatasetEntry& e) const;  // masks/<file name>
  std::string SegPath(const DatasetEntry& e) const;   // segs/<file name>
};

// Reads and validates a dataset folder; InputError naming the file and the reason.
Dataset ReadDataset(const std::string& dir);

// "images/000123.png" for image index 123.
std::string DatasetImageName(long index);

// EG3D's dataset.json text for (name, label) pairs, labels printed with 9 significant digits.
Json Eg3dLabelsJson(const std::vector<DatasetEntry>& entries);
// Parses one EG3D label (a JSON array of 25 finite numbers); throws InputError naming `source`.
CameraLabel ParseEg3dLabel(const Json& value, const std::string& source, const std::string& what);

// ReadJson that also turns number overflows (1e999) into an InputError naming the file.
Json ReadLabelsJson(const std::string& path);

// The "shard" entry of a data set manifest: shard `index` of `count`, subjects [first, first +
// num).
Json DatasetShardJson(int index, int count, int first, int num);

// The dataset manifest (shared by the teacher stage, merge and import, so that merged shards are
// byte-identical to one run).
Json MakeDatasetManifest(int resolution, const Json& teacher, const Json& shard,
                         const std::vector<DatasetEntry>& entries, int num_latents,
                         const Json& subjects, bool has_masks, bool has_segs);

}  // namespace gh::io
