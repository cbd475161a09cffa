#pragma once
// The checks a snapshot file passes before LibTorch reads any of it. LibTorch's reader trusts the
// file: it skips the zip CRCs, and a crafted pickle or class file sends its TorchScript type parser
// into unbounded recursion (a stack overflow, found by fuzz_snapshot). Our snapshots are written by
// torch::serialize::OutputArchive and hold a small, known vocabulary, so anything outside it is
// refused here with the path and the reason.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gh::model {

// One record of a zip archive: stored (its bytes inside the file's buffer) or deflated (LibTorch
// deflates its larger class files; `inflated` holds their bytes).
struct ZipRecord {
  std::string name;
  size_t offset = 0;                             // of the record's data in the file [bytes]
  size_t size = 0;                               // of the data in the file [bytes]
  size_t local_header = 0, directory_entry = 0;  // offsets of its two headers (CRC at +14, +16)
  bool deflated = false;
  std::string inflated;  // the bytes of a deflated record
};

// The bytes a record holds (`file` is the archive's buffer).
std::string RecordBytes(const std::string& file, const ZipRecord& record);

// The CRC-32 (zip, IEEE 802.3) of `size` bytes.
uint32_t Crc32(const unsigned char* data, size_t size);

// Walks the zip central directory (zip64 sizes and offsets where present), checks every record's
// local header, bounds and CRC-32 (unless `check_crc` is false; of the inflated bytes for a
// deflated record, whose declared size is checked before anything is allocated), and returns the
// records. Other compression methods are refused. InputError(path, ...) on any failure.
std::vector<ZipRecord> ReadStoredZipRecords(const std::string& path, const std::string& bytes,
                                            bool check_crc = true);

// Checks a TorchScript module archive (what OutputArchive writes) against the vocabulary ours
// hold: every pickle walks to STOP with known opcodes only and names only known globals (tensor
// rebuild, storages, OrderedDict, int lists, and module classes that the archive defines); every
// class file is `class Module(Module):` with attribute lines of plain types or defined module
// classes; the classes' references form no cycle. InputError(path, ...) otherwise.
void CheckModuleArchive(const std::string& path, const std::string& bytes,
                        const std::vector<ZipRecord>& records);

}  // namespace gh::model
