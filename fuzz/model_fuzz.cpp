// libFuzzer entry points of the readers that need LibTorch (see fuzz/CMakeLists.txt), selected by
// GH_FUZZ_TARGET: the hair PCA folder (ReadHairPca) and training snapshots (what LoadGenerator
// reads). An InputError is the expected answer to bad input; anything else (another exception, a
// crash, a sanitizer report, a hang, running out of memory) is a bug.
//
// The first byte of an input says what the rest is:
//   pca:      bits 0-6 pick the file of a whole, valid pca folder that the rest replaces;
//   pca.json's
//             digest of that file is updated unless bit 7 is set (the digest check would otherwise
//             stop nearly every mutation before the array checks).
//   snapshot: bit 0 set: the CRC-32 of every stored zip record is recomputed before reading (for
//             the same reason: mutations should reach LibTorch's reader and our checks).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/fileio.h"
#include "tiny_inputs.h"

namespace gh {
namespace {

const std::string kBase = "/tmp/gh_fuzz_" + std::to_string(getpid());

void WriteFile(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void FuzzPca(const uint8_t* data, size_t size) {
  static const fs::path dir = kBase + "_pca";
  static std::map<std::string, std::string> whole;
  if (whole.empty()) {
    WriteHairPca(dir.string(), fuzz::TinyPca());
    for (const std::string& name : fuzz::kPcaFolderFiles) whole[name] = ReadText(dir / name);
  }
  for (const auto& [name, bytes] : whole) WriteFile(dir / name, bytes);
  if (size == 0) return;
  const std::string& name = fuzz::kPcaFolderFiles[(data[0] & 0x7f) % fuzz::kPcaFolderFiles.size()];
  WriteFile(dir / name, std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  if (name != "pca.json" && !(data[0] & 0x80)) {
    Json manifest = Json::parse(whole["pca.json"]);
    manifest["file_digests"][name] = FileDigest(dir / name);
    WriteFile(dir / "pca.json", manifest.dump(2));
  }
  ReadHairPca(dir.string());
}

uint64_t Le(const std::string& b, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<uint64_t>(static_cast<uint8_t>(b[at + i])) << (8 * i);
  return v;
}

void PutLe32(std::string* b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

uint32_t Crc32(const char* data, size_t size) {
  uint32_t crc = 0xffffffffu;
  for (size_t i = 0; i < size; ++i) {
    crc ^= static_cast<uint8_t>(data[i]);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xffffffffu;
}

// Rewrites the CRC-32 of each stored record (central directory and local header) to match its
// bytes, as far as the zip structure can be followed (no zip64: the seeds are small).
void FixZipCrcs(std::string* b) {
  if (b->size() < 22) return;
  size_t eocd = b->size() - 22;
  while (eocd > 0 && Le(*b, eocd, 4) != 0x06054b50) --eocd;
  if (Le(*b, eocd, 4) != 0x06054b50) return;
  size_t p = Le(*b, eocd + 16, 4);
  for (uint64_t i = 0, n = Le(*b, eocd + 10, 2); i < n; ++i) {
    if (p + 46 > b->size() || Le(*b, p, 4) != 0x02014b50) return;
    const uint64_t size = Le(*b, p + 20, 4), local = Le(*b, p + 42, 4);
    if (Le(*b, p + 10, 2) == 0 && local + 30 <= b->size() && Le(*b, local, 4) == 0x04034b50) {
      const uint64_t at = local + 30 + Le(*b, local + 26, 2) + Le(*b, local + 28, 2);
      if (at <= b->size() && size <= b->size() - at) {
        const uint32_t crc = Crc32(b->data() + at, size);
        PutLe32(b, p + 16, crc);
        PutLe32(b, local + 14, crc);
      }
    }
    p += 46 + Le(*b, p + 28, 2) + Le(*b, p + 30, 2) + Le(*b, p + 32, 2);
  }
}

// LoadGenerator's steps (model/train.cpp, which needs the whole trainer to link).
void LoadSnapshot(const std::string& path) {
  torch::serialize::InputArchive archive = model::OpenCheckedArchive(path);
  c10::IValue format, text;
  if (!archive.try_read("format", format) || !format.isString() ||
      format.toStringRef() != "3dgh.snapshot")
    throw InputError(path, "not a 3dgh snapshot");
  if (!archive.try_read("generator_config", text) || !text.isString())
    throw InputError(path, "no generator_config");
  model::GeneratorConfig config;
  try {
    config = Json::parse(text.toStringRef()).get<model::GeneratorConfig>();
  } catch (const std::exception& e) {
    throw InputError(path, std::string("bad generator_config (") + e.what() + ")");
  }
  model::ValidateGeneratorConfig(config, path);
  model::Generator g(config);
  try {
    torch::serialize::InputArchive sub;
    archive.read("G_ema", sub);
    g->load(sub);
  } catch (const c10::Error& e) {
    throw InputError(path, "corrupt snapshot (" + model::OneLine(e) + ")");
  }
  model::ValidateLoadedGenerator(*g, path);
}

void FuzzSnapshot(const uint8_t* data, size_t size) {
  if (size == 0) return;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] & 1) FixZipCrcs(&bytes);
  const std::string path = kBase + ".pt";
  WriteFile(path, bytes);
  LoadSnapshot(path);
}

}  // namespace
}  // namespace gh

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string target = GH_FUZZ_TARGET;
  try {
    if (target == "pca") gh::FuzzPca(data, size);
    if (target == "snapshot") gh::FuzzSnapshot(data, size);
  } catch (const gh::InputError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "not an InputError: %s\n", e.what());
    std::abort();
  }
  return 0;
}
