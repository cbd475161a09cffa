#include "model/snapshot_io.h"

#include <cstdint>
#include <cstring>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"
#include "model/archive_check.h"

namespace gh::model {

namespace {

void CheckIndices(const torch::Tensor& t, int64_t limit, const std::string& what,
                  const std::string& path) {
  if (!t.defined() || t.numel() == 0) return;
  const int64_t lo = t.min().item<int64_t>(), hi = t.max().item<int64_t>();
  if (lo < 0 || hi >= limit) {
    throw InputError(path, "corrupt snapshot: " + what + " holds index " +
                               std::to_string(lo < 0 ? lo : hi) + " outside [0, " +
                               std::to_string(limit) + ")");
  }
}

}  // namespace

std::string OneLine(const c10::Error& e) {
  std::string text = e.what_without_backtrace();
  const auto newline = text.find('\n');
  if (newline != std::string::npos) text.resize(newline);
  return text;
}

void WriteArchiveAtomic(const std::string& path, torch::serialize::OutputArchive& archive) {
  std::ostringstream bytes;
  try {
    archive.save_to(bytes);
  } catch (const c10::Error& e) {
    throw Error("cannot serialise " + path + ": " + OneLine(e));
  }
  WriteBytesAtomic(path, bytes.str());
}

torch::serialize::InputArchive OpenCheckedArchive(const std::string& path) {
  RequireFile(path, "snapshot");
  const std::string bytes = ReadText(path);
  CheckModuleArchive(path, bytes, ReadStoredZipRecords(path, bytes));
  torch::serialize::InputArchive archive;
  try {
    std::istringstream in(bytes);
    // Onto the CPU whatever device wrote it: callers move the modules where they run.
    archive.load_from(in, torch::Device(torch::kCPU));
  } catch (const c10::Error& e) {
    throw InputError(path, "not a readable snapshot (" + OneLine(e) + ")");
  } catch (const std::exception& e) {
    throw InputError(path, std::string("not a readable snapshot (") + e.what() + ")");
  }
  return archive;
}

void ValidateGeneratorConfig(const GeneratorConfig& c, const std::string& path) {
  constexpr int kMaxCount = 50000000;
  for (int n : {c.face_vertices, c.face_faces, c.face_texels, c.hair_vertices, c.hair_faces,
                c.hair_texels, c.pca_components, c.z_dim, c.w_dim, c.channel_base, c.channel_max}) {
    if (n < 0 || n > kMaxCount)
      throw InputError(path,
                       "corrupt snapshot: generator_config holds a size of " + std::to_string(n));
  }
  if (c.texture_res < 1 || c.texture_res > 8192)
    throw InputError(path, "corrupt snapshot: texture_res " + std::to_string(c.texture_res));
}

namespace {
std::string StateKey(const torch::Tensor& param) {
  return c10::guts::to_string(param.unsafeGetTensorImpl());  // how torch::optim::Adam keys it
}
}  // namespace

void WriteAdamState(torch::serialize::OutputArchive& archive, torch::optim::Adam& optimizer) {
  int64_t index = 0;
  for (auto& group : optimizer.param_groups()) {
    for (auto& param : group.params()) {
      const std::string prefix = "p" + std::to_string(index++) + "_";
      const auto it = optimizer.state().find(StateKey(param));
      if (it == optimizer.state().end()) continue;
      auto& state = static_cast<torch::optim::AdamParamState&>(*it->second);
      archive.write(prefix + "step", c10::IValue(state.step()));
      archive.write(prefix + "exp_avg", state.exp_avg(), /*is_buffer=*/true);
      archive.write(prefix + "exp_avg_sq", state.exp_avg_sq(), /*is_buffer=*/true);
      if (state.max_exp_avg_sq().defined())
        archive.write(prefix + "max_exp_avg_sq", state.max_exp_avg_sq(), /*is_buffer=*/true);
    }
  }
  archive.write("num_params", c10::IValue(index));
}

bool ReadAdamState(torch::serialize::InputArchive& archive, torch::optim::Adam& optimizer,
                   const std::string& path) {
  c10::IValue count;
  if (!archive.try_read("num_params", count)) return false;
  int64_t index = 0;
  for (auto& group : optimizer.param_groups()) {
    for (auto& param : group.params()) {
      const std::string prefix = "p" + std::to_string(index++) + "_";
      c10::IValue step;
      if (!archive.try_read(prefix + "step", step)) continue;  // never stepped
      torch::Tensor avg, avg_sq, max_sq;
      if (!step.isInt() || !archive.try_read(prefix + "exp_avg", avg, true) ||
          !archive.try_read(prefix + "exp_avg_sq", avg_sq, true) ||
          !avg.sizes().equals(param.sizes()) || !avg_sq.sizes().equals(param.sizes())) {
        throw InputError(path, "corrupt snapshot: optimiser state of parameter " +
                                   std::to_string(index - 1) + " does not match the model");
      }
      auto state = std::make_unique<torch::optim::AdamParamState>();
      state->step(step.toInt());
      state->exp_avg(avg);
      state->exp_avg_sq(avg_sq);
      if (archive.try_read(prefix + "max_exp_avg_sq", max_sq, true)) state->max_exp_avg_sq(max_sq);
      optimizer.state()[StateKey(param)] = std::move(state);
    }
  }
  if (!count.isInt() || count.toInt() != index) {
    throw InputError(path, "corrupt snapshot: optimiser state for " +
                               std::to_string(count.isInt() ? count.toInt() : -1) +
                               " parameters, the model has " + std::to_string(index));
  }
  return true;
}

bool AllFinite(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (const auto& p : module.parameters())
    if (p.is_floating_point() && !torch::isfinite(p).all().item<bool>()) return false;
  for (const auto& b : module.buffers())
    if (b.is_floating_point() && !torch::isfinite(b).all().item<bool>()) return false;
  return true;
}

void ValidateLoadedGenerator(GeneratorImpl& g, const std::string& path) {
  const GeneratorConfig& c = g.config();
  const int64_t texels = static_cast<int64_t>(c.texture_res) * c.texture_res;
  const auto buffers = g.named_buffers();
  auto get = [&](const char* name) {
    return buffers.contains(name) ? buffers[name] : torch::Tensor();
  };
  CheckIndices(get("face_faces"), c.face_vertices, "face_faces", path);
  CheckIndices(get("hair_faces"), c.hair_vertices, "hair_faces", path);
  CheckIndices(get("face_corner_ids"), c.face_vertices, "face_corner_ids", path);
  CheckIndices(get("hair_corner_ids"), c.hair_vertices, "hair_corner_ids", path);
  CheckIndices(get("face_texel_index"), texels, "face_texel_index", path);
  CheckIndices(get("hair_texel_index"), texels, "hair_texel_index", path);
  if (!AllFinite(g))
    throw InputError(path, "corrupt snapshot: the generator holds NaN or infinite values");
}

}  // namespace gh::model
