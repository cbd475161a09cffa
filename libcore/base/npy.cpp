#include "base/npy.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <regex>

#include "base/error.h"
#include "base/fileio.h"

namespace gh {

namespace {
size_t ItemSize(const std::string& dtype) {
  if (dtype == "<f4" || dtype == "<i4") return 4;
  if (dtype == "<f8" || dtype == "<i8") return 8;
  if (dtype == "|u1") return 1;
  return 0;
}

template <typename T>
NpyArray MakeTyped(const std::vector<T>& values, const std::vector<int64_t>& shape,
                   const char* dtype) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = shape;
  if (a.NumElements() != static_cast<int64_t>(values.size())) {
    throw Error("MakeNpy: shape does not match the number of values");
  }
  a.bytes.resize(values.size() * sizeof(T));
  std::memcpy(a.bytes.data(), values.data(), a.bytes.size());
  return a;
}

// Element i of `bytes` read as a little-endian In, converted to Out.
template <typename In, typename Out>
void ConvertAll(const uint8_t* bytes, int64_t n, std::vector<Out>* out) {
  for (int64_t i = 0; i < n; ++i) {
    In v;
    std::memcpy(&v, bytes + i * sizeof(In), sizeof(In));
    (*out)[i] = static_cast<Out>(v);
  }
}

template <typename Out>
std::vector<Out> Convert(const NpyArray& a) {
  const int64_t n = a.NumElements();
  std::vector<Out> out(n);
  const uint8_t* p = a.bytes.data();
  if (a.dtype == "<f4") {
    ConvertAll<float>(p, n, &out);
  } else if (a.dtype == "<f8") {
    ConvertAll<double>(p, n, &out);
  } else if (a.dtype == "<i4") {
    ConvertAll<int32_t>(p, n, &out);
  } else if (a.dtype == "<i8") {
    ConvertAll<int64_t>(p, n, &out);
  } else {
    ConvertAll<uint8_t>(p, n, &out);
  }
  return out;
}
}  // namespace

int64_t NpyArray::NumElements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<double> NpyArray::AsDouble() const { return Convert<double>(*this); }
std::vector<float> NpyArray::AsFloat() const { return Convert<float>(*this); }

NpyArray MakeNpy(const std::vector<float>& v, const std::vector<int64_t>& s) {
  return MakeTyped(v, s, "<f4");
}
NpyArray MakeNpy(const std::vector<double>& v, const std::vector<int64_t>& s) {
  return MakeTyped(v, s, "<f8");
}
NpyArray MakeNpy(const std::vector<int32_t>& v, const std::vector<int64_t>& s) {
  return MakeTyped(v, s, "<i4");
}
NpyArray MakeNpy(const std::vector<int64_t>& v, const std::vector<int64_t>& s) {
  return MakeTyped(v, s, "<i8");
}

NpyArray ReadNpy(const std::string& path) {
  const std::string data = ReadText(path);
  if (data.size() < 10 || std::memcmp(data.data(), "\x93NUMPY", 6) != 0) {
    throw InputError(path, "not a NumPy .npy file (bad magic)");
  }
  const int major = static_cast<uint8_t>(data[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<uint8_t>(data[8]) | (static_cast<uint8_t>(data[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (data.size() < 12) throw InputError(path, "truncated .npy header");
    header_len = 0;
    for (int i = 0; i < 4; ++i)
      header_len |= static_cast<size_t>(static_cast<uint8_t>(data[8 + i])) << (8 * i);
    offset = 12;
  } else {
    throw InputError(path, ".npy format version " + std::to_string(major) + " is not supported");
  }
  if (offset + header_len > data.size()) throw InputError(path, "truncated .npy header");
  const std::string header = data.substr(offset, header_len);
  std::smatch m;
  NpyArray a;
  if (!std::regex_search(header, m, std::regex("'descr'\\s*:\\s*'([^']+)'"))) {
    throw InputError(path, ".npy header has no descr");
  }
  a.dtype = m[1];
  if (ItemSize(a.dtype) == 0) {
    throw InputError(path,
                     "dtype '" + a.dtype + "' is not supported (float32/64, int32/64, uint8)");
  }
  if (!std::regex_search(header, m, std::regex("'fortran_order'\\s*:\\s*(True|False)"))) {
    throw InputError(path, ".npy header has no fortran_order");
  }
  if (m[1] == "True") throw InputError(path, "Fortran-ordered arrays are not supported");
  if (!std::regex_search(header, m, std::regex("'shape'\\s*:\\s*\\(([^)]*)\\)"))) {
    throw InputError(path, ".npy header has no shape");
  }
  const std::string shape = m[1];
  std::regex num("\\d+");
  for (auto it = std::sregex_iterator(shape.begin(), shape.end(), num);
       it != std::sregex_iterator(); ++it) {
    // Checked against the file's size before anything trusts them (no overflow, no huge shape).
    const std::string digits = it->str();
    const uint64_t limit = data.size();
    uint64_t dim = 0;
    for (char c : digits) {
      dim = dim * 10 + static_cast<uint64_t>(c - '0');
      if (dim > limit) break;
    }
    a.shape.push_back(static_cast<int64_t>(std::min<uint64_t>(dim, limit + 1)));
  }
  const size_t body = offset + header_len;
  const uint64_t available = data.size() - body;
  uint64_t nbytes = ItemSize(a.dtype);
  for (int64_t d : a.shape) {
    if (d != 0 && nbytes > available / static_cast<uint64_t>(d)) {
      throw InputError(path, "shape " + shape + " needs more bytes than the file's " +
                                 std::to_string(available));
    }
    nbytes *= static_cast<uint64_t>(d);
  }
  if (available != nbytes) {
    throw InputError(path, "data size " + std::to_string(data.size() - body) +
                               " bytes does not match shape (" + std::to_string(nbytes) +
                               " expected)");
  }
  a.bytes.assign(data.begin() + body, data.end());
  return a;
}

void WriteNpy(const std::string& path, const NpyArray& a) {
  if (ItemSize(a.dtype) == 0) throw Error("WriteNpy: unsupported dtype " + a.dtype);
  if (a.bytes.size() != static_cast<size_t>(a.NumElements()) * ItemSize(a.dtype)) {
    throw Error("WriteNpy: byte count does not match shape");
  }
  std::string shape = "(";
  for (size_t i = 0; i < a.shape.size(); ++i) {
    shape += std::to_string(a.shape[i]);
    if (a.shape.size() == 1 || i + 1 < a.shape.size()) shape += ",";
    if (i + 1 < a.shape.size()) shape += " ";
  }
  shape += ")";
  std::string header =
      "{'descr': '" + a.dtype + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Pad so that the data starts on a 64-byte boundary, header ends with '\n'.
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(1);
  out += static_cast<char>(0);
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>((header.size() >> 8) & 0xff);
  out += header;
  out.append(reinterpret_cast<const char*>(a.bytes.data()), a.bytes.size());
  WriteTextAtomic(path, out);
}

}  // namespace gh
