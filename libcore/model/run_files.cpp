#include "model/run_files.h"

#include <sstream>
#include <string>

#include "base/fileio.h"
#include "base/image.h"

namespace gh::model {

void TruncateJsonl(const fs::path& path, double kimg) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return;
  std::string kept;
  if (kimg >= 0) {
    std::istringstream in(ReadText(path));
    for (std::string line; std::getline(in, line);) {
      const Json j = Json::parse(line, nullptr, false);
      if (j.is_object() && j.contains("kimg") && j["kimg"].is_number() &&
          j["kimg"].get<double>() <= kimg + 1e-9) {
        kept += line + "\n";
      }
    }
  }
  WriteTextAtomic(path, kept);
}

void CheckDatasetFiles(const io::Dataset& dataset) {
  for (const io::DatasetEntry& e : dataset.entries) {
    CheckImageHeader(dataset.ImagePath(e));
    if (dataset.has_masks) CheckImageHeader(dataset.MaskPath(e));
    if (dataset.has_segs) CheckImageHeader(dataset.SegPath(e));
  }
}

}  // namespace gh::model
