#pragma once
// NumPy .npy (format 1.0 / 2.0) read and write: float32, float64, int32, int64, uint8, C order.
#include <cstdint>
#include <string>
#include <vector>

namespace gh {

struct NpyArray {
  std::string dtype;           // numpy descr: "<f4", "<f8", "<i4", "<i8", "|u1"
  std::vector<int64_t> shape;  // C order
  std::vector<uint8_t> bytes;  // raw little-endian data

  int64_t NumElements() const;
  // Values converted to double / float (any supported dtype).
  std::vector<double> AsDouble() const;
  std::vector<float> AsFloat() const;
};

NpyArray ReadNpy(const std::string& path);  // throws InputError naming path and reason
void WriteNpy(const std::string& path, const NpyArray& array);  // atomic

NpyArray MakeNpy(const std::vector<float>& values, const std::vector<int64_t>& shape);
NpyArray MakeNpy(const std::vector<double>& values, const std::vector<int64_t>& shape);
NpyArray MakeNpy(const std::vector<int32_t>& values, const std::vector<int64_t>& shape);
NpyArray MakeNpy(const std::vector<int64_t>& values, const std::vector<int64_t>& shape);

}  // namespace gh
