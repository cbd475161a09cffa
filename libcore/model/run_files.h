#pragma once
// Files of a training run folder that outlive one invocation: the .jsonl logs cut back to the
// resumed snapshot, and the up-front check of the data set's files.
#include <filesystem>

#include "io/dataset.h"

namespace gh::model {

// Keeps the lines of a run's .jsonl log up to `kimg` (none when kimg < 0): a resumed run repeats
// no tick, and a fresh run does not append to an old run's lines.
void TruncateJsonl(const std::filesystem::path& path, double kimg);

// A header check of every file of the data set, so that a corrupt image fails the run now and
// names the file, not when it is first sampled hours in.
void CheckDatasetFiles(const io::Dataset& dataset);

}  // namespace gh::model
