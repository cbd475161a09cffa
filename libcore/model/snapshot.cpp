#include "model/snapshot.h"

#include <regex>

#include "base/error.h"
#include "io/formats.h"
#include "model/snapshot_io.h"
namespace gh::model {

namespace {

torch::serialize::InputArchive OpenSnapshot(const std::string& path) {
  torch::serialize::InputArchive archive = OpenCheckedArchive(path);
  c10::IValue format;
  if (!archive.try_read("format", format) || !format.isString() ||
      format.toStringRef() != io::kSnapshotFormat.name) {
    throw InputError(path, "not a 3dgh snapshot (format field missing or different)");
  }
  return archive;
}

GeneratorConfig ReadGeneratorConfig(torch::serialize::InputArchive& archive,
                                    const std::string& path) {
  c10::IValue text;
  if (!archive.try_read("generator_config", text) || !text.isString())
    throw InputError(path, "snapshot has no generator_config");
  GeneratorConfig config;
  try {
    config = Json::parse(text.toStringRef()).get<GeneratorConfig>();
  } catch (const std::exception& e) {
    throw InputError(path, std::string("bad generator_config (") + e.what() + ")");
  }
  ValidateGeneratorConfig(config, path);
  return config;
}

Json ReadRunOptions(torch::serialize::InputArchive& archive, const std::string& path) {
  c10::IValue text;
  if (!archive.try_read("options", text)) return Json::object();  // a snapshot made elsewhere
  if (!text.isString()) throw InputError(path, "snapshot's options are not text");
  Json options = Json::parse(text.toStringRef(), nullptr, /*allow_exceptions=*/false);
  if (!options.is_object()) throw InputError(path, "snapshot's options are not a JSON object");
  return options;
}

int64_t ReadInt(torch::serialize::InputArchive& archive, const char* key) {
  c10::IValue v;
  if (!archive.try_read(key, v) || !v.isInt()) throw Error(std::string("no integer '") + key + "'");
  return v.toInt();
}

// The networks, optimisers and counters of an opened snapshot.
TrainState ReadTraining(torch::serialize::InputArchive& archive, const TrainNetworks& nets,
                        const std::string& path) {
  torch::serialize::InputArchive ga, ea, da, goa, doa;
  archive.read("G", ga);
  archive.read("G_ema", ea);
  archive.read("D", da);
  archive.read("G_opt", goa);
  archive.read("D_opt", doa);
  nets.g->load(ga);
  nets.g_ema->load(ea);
  nets.d->load(da);
  if (!ReadAdamState(goa, nets.g_opt, path)) nets.g_opt.load(goa);  // older LibTorch-format state
  if (!ReadAdamState(doa, nets.d_opt, path)) nets.d_opt.load(doa);
  TrainState st;
  st.step = ReadInt(archive, "step");
  st.nimg = ReadInt(archive, "nimg");
  st.tick = static_cast<int>(ReadInt(archive, "tick"));
  return st;
}

// The generator's UV layout tensors and their snapshot entry names.
std::vector<std::pair<std::string, torch::Tensor*>> UvLayoutEntries(GeneratorImpl& g) {
  return {{"face_uv_coords", &g.face_uv_coords},
          {"face_uv_index", &g.face_uv_index},
          {"hair_uv_coords", &g.hair_uv_coords},
          {"hair_uv_index", &g.hair_uv_index}};
}

}  // namespace

void SaveSnapshot(const fs::path& path, const TrainNetworks& nets, const TrainState& st,
                  const Json& options) {
  torch::serialize::OutputArchive archive;
  archive.write("format", torch::IValue(std::string(io::kSnapshotFormat.name)));
  archive.write("version", torch::IValue(static_cast<int64_t>(io::kSnapshotFormat.version)));
  archive.write("generator_config", torch::IValue(Json(nets.g->config()).dump()));
  archive.write("options", torch::IValue(options.dump()));
  archive.write("step", torch::IValue(static_cast<int64_t>(st.step)));
  archive.write("nimg", torch::IValue(static_cast<int64_t>(st.nimg)));
  archive.write("tick", torch::IValue(static_cast<int64_t>(st.tick)));
  torch::serialize::OutputArchive ga, ea, da, goa, doa;
  nets.g->save(ga);
  nets.g_ema->save(ea);
  nets.d->save(da);
  WriteAdamState(goa, nets.g_opt);
  WriteAdamState(doa, nets.d_opt);
  archive.write("G", ga);
  archive.write("G_ema", ea);
  archive.write("D", da);
  // The templates' UV layouts (exported meshes keep them); a snapshot without them still loads.
  for (const auto& [name, t] : UvLayoutEntries(*nets.g_ema)) {
    if (t->defined()) archive.write(name, *t);
  }
  archive.write("G_opt", goa);
  archive.write("D_opt", doa);
  WriteArchiveAtomic(path.string(), archive);
}

TrainState LoadSnapshot(const std::string& path, const TrainNetworks& nets) {
  auto archive = OpenSnapshot(path);
  const GeneratorConfig stored = ReadGeneratorConfig(archive, path);
  if (Json(stored) != Json(nets.g->config())) {
    throw InputError(path, "snapshot architecture or assets differ from these options");
  }
  TrainState st;
  try {
    st = ReadTraining(archive, nets, path);
  } catch (const c10::Error& e) {
    throw InputError(path, "corrupt snapshot (" + OneLine(e) + ")");
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw InputError(path, std::string("corrupt snapshot (") + e.what() + ")");
  }
  ValidateLoadedGenerator(*nets.g_ema, path);
  if (!AllFinite(*nets.g) || !AllFinite(*nets.d) || st.step < 0 || st.nimg < 0) {
    throw InputError(path, "corrupt snapshot: NaN or infinite weights, or a negative step");
  }
  return st;
}

void MoveAdamState(torch::optim::Adam& opt, const torch::Device& device) {
  for (auto& entry : opt.state()) {
    auto& state = static_cast<torch::optim::AdamParamState&>(*entry.second);
    state.exp_avg(state.exp_avg().to(device));
    state.exp_avg_sq(state.exp_avg_sq().to(device));
    if (state.max_exp_avg_sq().defined()) state.max_exp_avg_sq(state.max_exp_avg_sq().to(device));
  }
}

Generator LoadGenerator(const std::string& snapshot_path, const torch::Device& device,
                        Json* run_options) {
  auto archive = OpenSnapshot(snapshot_path);
  if (run_options) *run_options = ReadRunOptions(archive, snapshot_path);
  Generator g(ReadGeneratorConfig(archive, snapshot_path));
  try {
    torch::serialize::InputArchive sub;
    archive.read("G_ema", sub);
    g->load(sub);
  } catch (const c10::Error& e) {
    throw InputError(snapshot_path, "corrupt snapshot (" + OneLine(e) + ")");
  }
  ValidateLoadedGenerator(*g, snapshot_path);
  for (const auto& [name, t] : UvLayoutEntries(*g)) {
    torch::Tensor stored;
    if (archive.try_read(name, stored)) *t = stored;
  }
  g->to(device);
  g->eval();
  return g;
}

std::string FindLatestSnapshot(const std::string& dir) {
  if (!fs::is_directory(dir)) return "";
  const std::regex pattern(R"(network-snapshot-(\d+)\.pt)");
  std::string best;
  long best_kimg = -1;
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch match;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, match, pattern)) {
      const long kimg = std::stol(match[1]);
      if (kimg > best_kimg) {
        best_kimg = kimg;
        best = entry.path().string();
      }
    }
  }
  return best;
}

}  // namespace gh::model
