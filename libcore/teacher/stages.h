#pragma once
// The `make-dataset` stages built on the procedural teacher: synthetic studio captures (fit-hair's
// input), the GAN's training set (optionally in shards), merging shards, and importing renders
// made elsewhere (e.g. PanoHead with known seeds).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/camera.h"

namespace gh {

// The capture dome: `count` cameras looking at the origin from `distance`, in rings above, level
// with and below the head and a few on top (EG3D orbit cameras, full-head focal length).
std::vector<Camera> CaptureDome(int count, double distance);

// `make-dataset capture`: per subject a folder with cameras.krt (a dome of cameras),
// seg/<camera>.png, head.obj and manifest.json (format "3dgh.capture" v1); preview.png, a contact
// sheet.
struct CaptureOptions {
  std::string out = "out/capture";  // output folder, one sub-folder per subject
  int subjects = 4;                 // number of subjects; subject i uses seed + i
  int cameras = 24;                 // cameras in the dome (>= 16): rings around and above the head
  int res = 512;                    // pixels, width and height of every camera image
  uint32_t seed = 1000;             // seed of subject 0's latent
  double distance = 2.7;            // world units, camera distance from the head centre
  int head_mesh_res = 112;          // grid cells per side for meshing head.obj
  bool antialias = true;            // supersample label edges
  bool preview = true;              // write preview.png
  std::string shard;                // "I/N": capture only shard I of N (contiguous subject ranges)
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CaptureOptions, out, subjects, cameras, res, seed,
                                                distance, head_mesh_res, antialias, preview, shard)
void RunCapture(const CaptureOptions& options);

// `make-dataset teacher`: the GAN's training set in the EG3D layout (conventions.md).
struct TeacherDatasetOptions {
  std::string out = "out/dataset";  // output folder
  int subjects = 100;               // subjects in the whole dataset; subject i uses seed + i
  int views = 8;                    // camera poses per subject (360-degree sampler)
  int res = 512;                    // pixels, image width and height
  uint32_t seed = 0;                // seed of subject 0 (its latent and its poses)
  std::string shard = "";           // "I/N": only subjects of shard I of N (contiguous); "" = all
  double pitch_mean_deg = 0.0;      // degrees, mean camera pitch (positive looks from below)
  double pitch_std_deg = 10.0;      // degrees, std of the normal pitch distribution
  double pitch_max_deg = 30.0;      // degrees, |pitch| bound
  bool pitch_uniform = false;       // uniform pitch in [-max, max] instead of the normal
  bool antialias = true;            // supersample pixels at material and depth edges
  bool preview = true;              // write preview.png (rows = subjects, yaw 0..180, segmentation)
  int preview_subjects = 6;         // rows of the preview
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(TeacherDatasetOptions, out, subjects, views, res,
                                                seed, shard, pitch_mean_deg, pitch_std_deg,
                                                pitch_max_deg, pitch_uniform, antialias, preview,
                                                preview_subjects)
void RunTeacherDataset(const TeacherDatasetOptions& options);

// `make-dataset merge`: joins the shards of one teacher run into the dataset a single run writes.
struct MergeOptions {
  std::vector<std::string> inputs;  // shard folders (any order)
  std::string out = "";             // output folder (must not exist)
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(MergeOptions, inputs, out)
void RunMerge(const MergeOptions& options);

// `make-dataset import`: validates renders made elsewhere and converts them into our layout.
// The labels in dataset.json are grouped by subject in latent order, the same number per subject.
// RGB is composited onto white with the mask; without masks the mask is seg > 0.
struct ImportOptions {
  std::string images = "";   // folder the names in dataset.json are relative to
  std::string labels = "";   // EG3D dataset.json with the camera labels
  std::string masks = "";    // folder of masks (same names; 8-bit, 255 = head); optional
  std::string segs = "";     // folder of 0/1/2 segmentations (same names); optional
  std::string latents = "";  // .npy of N x 512 latents; or give seeds
  std::string seeds = "";  // seed list ("0-99,120") whose latents are RandomState(seed).randn(512)
  std::string out = "";    // output folder (must not exist)
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ImportOptions, images, labels, masks, segs, latents,
                                                seeds, out)
void RunImport(const ImportOptions& options);

// Shard "I/N" -> (I, N); "" -> (0, 1). Throws OptionError naming `field`.
void ParseShard(const std::string& text, int* index, int* count,
                const std::string& field = "shard");
// Subjects [first, first + num) of shard `index` of `count` over `subjects`.
void ShardRange(int subjects, int index, int count, int* first, int* num);

}  // namespace gh
