#include "splat/ply.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"

namespace gh::splat {
namespace {

constexpr double kMinOpacity = 1e-6;
constexpr double kMinScale = 1e-30;

bool LittleEndianHost() {
  const uint16_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

void CheckSize(const std::vector<float>& v, size_t expected, const char* name) {
  if (v.size() != expected) {
    throw Error("GaussianCloud: '" + std::string(name) + "' has " + std::to_string(v.size()) +
                " values, expected " + std::to_string(expected));
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      throw Error("GaussianCloud: '" + std::string(name) + "' value " + std::to_string(i) +
                  " is not finite");
    }
  }
}

std::vector<std::string> PropertyNames(int num_rest) {
  std::vector<std::string> names = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"};
  for (int i = 0; i < num_rest; ++i) names.push_back("f_rest_" + std::to_string(i));
  for (const char* n :
       {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"}) {
    names.push_back(n);
  }
  return names;
}

}  // namespace

void GaussianCloud::Check() const {
  const size_t n = size();
  if (num_rest < 0) throw Error("GaussianCloud: num_rest is negative");
  CheckSize(means, 3 * n, "means");
  CheckSize(quats, 4 * n, "quats");
  CheckSize(scales, 3 * n, "scales");
  CheckSize(opacities, n, "opacities");
  CheckSize(rgb, 3 * n, "rgb");
  CheckSize(f_rest, n * num_rest, "f_rest");
}

std::string GaussianPlyHeader(size_t count, int num_rest) {
  std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(count) + "\n";
  for (const std::string& name : PropertyNames(num_rest)) header += "property float " + name + "\n";
  header += "end_header\n";
  return header;
}

void WriteGaussianPly(const std::string& path, const GaussianCloud& cloud) {
  cloud.Check();
  if (!LittleEndianHost()) throw Error("WriteGaussianPly: big-endian hosts are not supported");
  const size_t n = cloud.size();
  const int stride = 17 + cloud.num_rest;
  std::vector<float> rows(n * stride);
  for (size_t i = 0; i < n; ++i) {
    float* r = rows.data() + i * stride;
    for (int k = 0; k < 3; ++k) r[k] = cloud.means[3 * i + k];
    r[3] = r[4] = r[5] = 0.0f;
    // The transforms in double, rounded once to float.
    for (int k = 0; k < 3; ++k) r[6 + k] = float((double(cloud.rgb[3 * i + k]) - 0.5) / kShC0);
    for (int k = 0; k < cloud.num_rest; ++k) r[9 + k] = cloud.f_rest[i * cloud.num_rest + k];
    float* tail = r + 9 + cloud.num_rest;
    const double o = std::clamp(double(cloud.opacities[i]), kMinOpacity, 1.0 - kMinOpacity);
    tail[0] = float(std::log(o / (1.0 - o)));
    for (int k = 0; k < 3; ++k) {
      const double s = double(cloud.scales[3 * i + k]);
      if (!(s >= 0)) {
        throw Error("WriteGaussianPly: scale " + std::to_string(3 * i + k) + " is negative");
      }
      tail[1 + k] = float(std::log(std::max(s, kMinScale)));
    }
    for (int k = 0; k < 4; ++k) tail[4 + k] = cloud.quats[4 * i + k];
  }
  std::string bytes = GaussianPlyHeader(n, cloud.num_rest);
  const size_t header_size = bytes.size();
  bytes.resize(header_size + rows.size() * sizeof(float));
  std::memcpy(bytes.data() + header_size, rows.data(), rows.size() * sizeof(float));
  WriteTextAtomic(path, bytes);
}

GaussianCloud ReadGaussianPly(const std::string& path) {
  const std::string bytes = ReadText(path);
  if (!LittleEndianHost()) throw InputError(path, "big-endian hosts are not supported");
  std::istringstream in(bytes);
  std::string line;
  auto next_line = [&](const char* expecting) {
    if (!std::getline(in, line)) {
      throw InputError(path, std::string("header ends early, expected ") + expecting);
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
  };
  next_line("'ply'");
  if (line != "ply") throw InputError(path, "not a .ply file (first line is not 'ply')");
  int64_t count = -1;
  std::map<std::string, int> column;  // property name -> index in a row
  int num_columns = 0;
  bool format_seen = false;
  while (true) {
    next_line("'end_header'");
    if (line == "end_header") break;
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) continue;
    if (keyword == "format") {
      std::string format, version;
      words >> format >> version;
      if (format != "binary_little_endian") {
        throw InputError(path, "format '" + format +
                                   "' is not supported, expected "
                                   "binary_little_endian");
      }
      format_seen = true;
    } else if (keyword == "element") {
      std::string name;
      int64_t n = -1;
      words >> name >> n;
      if (name != "vertex" || count >= 0) {
        throw InputError(path, "element '" + name + "': only one 'vertex' element is supported");
      }
      if (!words || n < 0) throw InputError(path, "bad vertex count in '" + line + "'");
      count = n;
    } else if (keyword == "property") {
      std::string type, name;
      words >> type >> name;
      if (count < 0) throw InputError(path, "property before the vertex element: " + line);
      if (type != "float" && type != "float32") {
        throw InputError(path, "property '" + name + "' has type '" + type +
                                   "', only float properties are supported");
      }
      if (!column.emplace(name, num_columns).second) {
        throw InputError(path, "property '" + name + "' appears twice");
      }
      ++num_columns;
    } else {
      throw InputError(path, "unexpected header line '" + line + "'");
    }
  }
  if (!format_seen) throw InputError(path, "header has no 'format' line");
  if (count < 0) throw InputError(path, "header has no 'element vertex' line");
  const auto require = [&](const std::string& name) {
    const auto it = column.find(name);
    if (it == column.end()) throw InputError(path, "missing property '" + name + "'");
    return it->second;
  };
  GaussianCloud cloud;
  while (column.count("f_rest_" + std::to_string(cloud.num_rest))) ++cloud.num_rest;
  std::vector<int> cols;
  for (const std::string& name : PropertyNames(cloud.num_rest)) {
    cols.push_back(name[0] == 'n' && name.size() == 2 ? -1 : require(name));
  }
  const std::streamoff header_end = in.tellg();
  const size_t data_start = header_end < 0 ? bytes.size() : static_cast<size_t>(header_end);
  const size_t row_bytes = size_t(num_columns) * sizeof(float);
  // Compared by division: count x row_bytes of a corrupt header could overflow.
  if (row_bytes == 0 || size_t(count) > (bytes.size() - data_start) / row_bytes) {
    throw InputError(path, "truncated: " + std::to_string(count) + " Gaussians of " +
                               std::to_string(row_bytes) + " bytes need more than the file's " +
                               std::to_string(bytes.size() - data_start) + " bytes of data");
  }
  const size_t expected = data_start + size_t(count) * row_bytes;
  if (bytes.size() < expected) {
    throw InputError(path, "truncated: " + std::to_string(count) + " Gaussians need " +
                               std::to_string(expected) + " bytes, the file has " +
                               std::to_string(bytes.size()));
  }
  const size_t n = size_t(count);
  cloud.means.resize(3 * n);
  cloud.quats.resize(4 * n);
  cloud.scales.resize(3 * n);
  cloud.opacities.resize(n);
  cloud.rgb.resize(3 * n);
  cloud.f_rest.resize(n * cloud.num_rest);
  const int rest = cloud.num_rest;
  std::vector<float> row(num_columns);
  for (size_t i = 0; i < n; ++i) {
    std::memcpy(row.data(), bytes.data() + data_start + i * row_bytes, row_bytes);
    for (int k = 0; k < num_columns; ++k) {
      if (!std::isfinite(row[k])) {
        throw InputError(path, "Gaussian " + std::to_string(i) + " has a value that is not finite");
      }
    }
    for (int k = 0; k < 3; ++k) cloud.means[3 * i + k] = row[cols[k]];
    for (int k = 0; k < 3; ++k)
      cloud.rgb[3 * i + k] = float(0.5 + kShC0 * double(row[cols[6 + k]]));
    for (int k = 0; k < rest; ++k) cloud.f_rest[i * rest + k] = row[cols[9 + k]];
    const int* tail = cols.data() + 9 + rest;
    cloud.opacities[i] = float(1.0 / (1.0 + std::exp(-double(row[tail[0]]))));
    for (int k = 0; k < 3; ++k) cloud.scales[3 * i + k] = float(std::exp(double(row[tail[1 + k]])));
    for (int k = 0; k < 4; ++k) cloud.quats[4 * i + k] = row[tail[4 + k]];
  }
  return cloud;
}

}  // namespace gh::splat
