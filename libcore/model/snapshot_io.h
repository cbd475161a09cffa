#pragma once
// Snapshot files checked on the way in and out: written through memory with every write checked
// (a full disk is a clear error, never a truncated file), read only after the CRC of every zip
// record matched and the pickles and class files passed model/archive_check.h (LibTorch's reader
// checks neither), and the loaded generator's index buffers
// checked against the sizes they index, so a corrupt file is an InputError, never a crash.
#include <torch/torch.h>

#include <string>

#include "model/generator.h"

namespace gh::model {

// Serialises `archive` in memory and writes it atomically to `path`. The archive's inner folder
// name is fixed ("archive"), not derived from a random temporary file name.
void WriteArchiveAtomic(const std::string& path, torch::serialize::OutputArchive& archive);

// Opens a snapshot after checking its zip structure, the CRC-32 of every stored record, and its
// pickles and class files (model/archive_check.h).
// InputError naming the path and one-line reason (no C++ backtrace) on any failure.
torch::serialize::InputArchive OpenCheckedArchive(const std::string& path);

// Throws InputError(path, ...) when a config's sizes are absurd (before anything is allocated).
void ValidateGeneratorConfig(const GeneratorConfig& config, const std::string& path);

// Index buffers (faces, texel corners, texel indices) within the sizes they index, and every
// floating parameter and buffer finite. InputError naming `path` otherwise.
void ValidateLoadedGenerator(GeneratorImpl& generator, const std::string& path);

// Adam's per-parameter state by parameter position. LibTorch's own format keys it by the tensors'
// memory addresses, so identical runs wrote different bytes; this one is reproducible.
void WriteAdamState(torch::serialize::OutputArchive& archive, torch::optim::Adam& optimizer);
// Loads what WriteAdamState wrote; returns false when the archive holds none (an older snapshot
// in LibTorch's format, which the caller loads with optimizer.load()).
bool ReadAdamState(torch::serialize::InputArchive& archive, torch::optim::Adam& optimizer,
                   const std::string& path);

// True when every floating parameter and buffer of `module` is finite.
bool AllFinite(torch::nn::Module& module);

// The message of a c10::Error without its backtrace.
std::string OneLine(const c10::Error& e);

}  // namespace gh::model
