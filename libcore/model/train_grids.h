#pragma once
// The image grids of a run folder: reals.png (the first batch: RGB, mask and segmentation rows)
// and fakes<kimg>.png (per grid seed a row of RGB views over yaw 0..180 and one of segmentations).
#include <torch/torch.h>

#include "base/fileio.h"
#include "model/data.h"
#include "model/generator.h"
#include "model/train_options.h"

namespace gh::model {

void WriteFakesGrid(Generator& g, const TrainOptions& o, const fs::path& path,
                    torch::Device device);
void WriteRealsGrid(const TrainBatch& b, const fs::path& path);

}  // namespace gh::model
