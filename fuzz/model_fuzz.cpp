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
#include "model/archive_check.h"
#include "model/snapshot.h"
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
    geom::WriteHairPca(dir.string(), fuzz::TinyPca());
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
  geom::ReadHairPca(dir.string());
}

// Rewrites the CRC-32 of each stored record (central directory and local header) to match its
// bytes, where the zip structure can be followed.
void FixZipCrcs(std::string* b) {
  std::vector<model::ZipRecord> records;
  try {
    records = model::ReadStoredZipRecords("fuzz input", *b, /*check_crc=*/false);
  } catch (const InputError&) {
    return;  // the reader refuses its structure anyway
  }
  for (const model::ZipRecord& r : records) {
    const std::string held = model::RecordBytes(*b, r);
    const uint32_t crc =
        model::Crc32(reinterpret_cast<const unsigned char*>(held.data()), held.size());
    for (size_t at : {r.local_header + 14, r.directory_entry + 16})
      for (int i = 0; i < 4; ++i) (*b)[at + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
  }
}

void FuzzSnapshot(const uint8_t* data, size_t size) {
  if (size == 0) return;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] & 1) FixZipCrcs(&bytes);
  const std::string path = kBase + ".pt";
  WriteFile(path, bytes);
  model::LoadGenerator(path, torch::kCPU);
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
