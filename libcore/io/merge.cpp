#include "io/merge.h"

#include <algorithm>
#include <set>

#include "base/error.h"
#include "base/log.h"
#include "base/npy.h"
#include "base/rng.h"
#include "io/dataset.h"
#include "io/staging_dir.h"

namespace gh::io {

MergeSummary MergeShards(const std::vector<std::string>& inputs, const std::string& out,
                         const std::function<void(const fs::path&)>& finish) {
  struct Shard {
    Dataset data;
    int index = 0, count = 0, first = 0, num = 0;
  };
  std::vector<Shard> shards;
  for (const std::string& dir : inputs) {
    Shard s;
    s.data = ReadDataset(dir);
    const fs::path mp = fs::path(dir) / "manifest.json";
    const Json shard = JsonGet<Json>(s.data.manifest, "shard", mp);
    s.index = JsonGet<int>(shard, "index", mp);
    s.count = JsonGet<int>(shard, "count", mp);
    s.first = JsonGet<int>(shard, "first_subject", mp);
    s.num = JsonGet<int>(shard, "num_subjects", mp);
    shards.push_back(std::move(s));
  }
  const Shard& ref = shards.front();
  const std::string ref_path = (fs::path(inputs.front()) / "manifest.json").string();
  const Json& ref_teacher = ref.data.manifest["teacher"];
  std::set<int> seen;
  for (size_t i = 0; i < shards.size(); ++i) {
    const Shard& s = shards[i];
    const std::string path = (fs::path(inputs[i]) / "manifest.json").string();
    if (s.data.manifest["teacher"] != ref_teacher) {
      throw InputError(path, "teacher parameters differ from " + ref_path);
    }
    if (s.data.resolution != ref.data.resolution) {
      throw InputError(path, "resolution " + std::to_string(s.data.resolution) + " differs from " +
                                 std::to_string(ref.data.resolution) + " in " + ref_path);
    }
    if (s.data.has_masks != ref.data.has_masks || s.data.has_segs != ref.data.has_segs) {
      throw InputError(path, "masks/segmentations present in one shard but not in " + ref_path);
    }
    if (s.count != ref.count) {
      throw InputError(path, "is shard " + std::to_string(s.index) + " of " +
                                 std::to_string(s.count) + " but " + ref_path + " is of " +
                                 std::to_string(ref.count));
    }
    if (!seen.insert(s.index).second) {
      throw InputError(path, "shard " + std::to_string(s.index) + " is given twice");
    }
  }
  if (static_cast<int>(seen.size()) != ref.count) {
    std::string missing;
    for (int i = 0; i < ref.count; ++i) {
      if (!seen.count(i)) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
    }
    throw InputError(ref_path, "shards missing from the inputs: " + missing);
  }
  std::sort(shards.begin(), shards.end(),
            [](const Shard& a, const Shard& b) { return a.index < b.index; });
  int expected_first = 0;
  for (const Shard& s : shards) {
    if (s.first != expected_first) {
      throw InputError(s.data.root + "/manifest.json", "starts at subject " +
                                                           std::to_string(s.first) + ", expected " +
                                                           std::to_string(expected_first));
    }
    expected_first += s.num;
  }
  const int total = expected_first;
  if (ref_teacher.contains("subjects") && ref_teacher["subjects"].get<int>() != total) {
    throw InputError(ref_path, "shards hold " + std::to_string(total) + " subjects, the run has " +
                                   ref_teacher["subjects"].dump());
  }
  StagingDir staging(out);
  const fs::path tmp = staging.path();
  for (const char* sub : {"images", "masks", "segs"}) fs::create_directories(tmp / sub);
  std::vector<DatasetEntry> entries;
  std::vector<float> latents;
  Json subjects = Json::array();
  Progress progress("merge images", [&] {
    long n = 0;
    for (const Shard& s : shards) n += static_cast<long>(s.data.entries.size());
    return n;
  }());
  for (const Shard& s : shards) {
    for (DatasetEntry e : s.data.entries) {
      const std::string file = fs::path(e.image).filename().string();
      if (fs::exists(tmp / e.image))
        throw InputError(s.data.ImagePath(e), "image name appears in two shards");
      fs::copy_file(s.data.ImagePath(e), tmp / e.image);
      if (s.data.has_masks) fs::copy_file(s.data.MaskPath(e), tmp / "masks" / file);
      if (s.data.has_segs) fs::copy_file(s.data.SegPath(e), tmp / "segs" / file);
      e.latent_row += s.first;
      entries.push_back(e);
      progress.Step();
    }
    latents.insert(latents.end(), s.data.latents.begin(), s.data.latents.end());
    for (const Json& subject : s.data.manifest["subjects"]) subjects.push_back(subject);
  }
  progress.Finish();
  WriteNpy((tmp / "latents.npy").string(), MakeNpy(latents, {total, kLatentDim}));
  WriteJsonAtomic(tmp / "dataset.json", Eg3dLabelsJson(entries));
  WriteJsonAtomic(
      tmp / "manifest.json",
      MakeDatasetManifest(ref.data.resolution, ref_teacher, DatasetShardJson(0, 1, 0, total),
                          entries, total, subjects, ref.data.has_masks, ref.data.has_segs));
  if (finish) finish(tmp);
  staging.Publish();
  return MergeSummary{static_cast<int>(shards.size()), total, static_cast<long>(entries.size())};
}

}  // namespace gh::io
