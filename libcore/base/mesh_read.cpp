// Checked OBJ and PLY mesh readers. OpenMesh's readers drop bad faces with a warning, loop forever
// on some truncated or non-numeric files and allocate whatever a header claims; these read every
// value, check it and name the file, line (or element) and reason instead.
#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/fileio.h"
#include "base/mesh.h"

namespace gh {

namespace {

// World units: the head lies inside [-0.5, 0.5]^3; a mesh in millimetres still fits.
constexpr double kMaxCoordinate = 1e4;

struct RawMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector2d> vertex_uvs;  // PLY: one per vertex, or empty
  std::vector<Eigen::Vector2d> uvs;         // OBJ: the vt list
  std::vector<std::array<int, 3>> faces;
  std::vector<std::array<int, 3>> face_uvs;  // OBJ: indices into uvs, or empty
};

bool ParseDouble(const std::string& token, double* value) {
  if (token.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(token.c_str(), &end);
  return end == token.c_str() + token.size();
}

bool ParseIndex(const std::string& token, long long* value) {
  if (token.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *value = std::strtoll(token.c_str(), &end, 10);
  return errno == 0 && end == token.c_str() + token.size();
}

void CheckVertex(const std::string& path, const std::string& where, const Eigen::Vector3d& p) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(p[k])) throw InputError(path, where + ": vertex coordinate is not finite");
    if (std::abs(p[k]) > kMaxCoordinate) {
      throw InputError(path, where + ": vertex coordinate " + std::to_string(p[k]) +
                                 " is beyond +-" + std::to_string(kMaxCoordinate) + " world units");
    }
  }
}

// Resolves a 1-based (or negative, relative) OBJ index into [0, count).
int ObjIndex(const std::string& path, int line, long long index, size_t count, const char* what) {
  const long long resolved = index > 0 ? index - 1 : static_cast<long long>(count) + index;
  if (index == 0 || resolved < 0 || resolved >= static_cast<long long>(count)) {
    throw InputError(path, "line " + std::to_string(line) + ": " + what + " index " +
                               std::to_string(index) + " is out of range (" +
                               std::to_string(count) + " defined so far)");
  }
  return static_cast<int>(resolved);
}

RawMesh ReadObj(const std::string& path, const std::string& text) {
  RawMesh raw;
  std::istringstream in(text);
  std::string line_text;
  int line = 0;
  bool any_face_uv = false, any_face_without_uv = false;
  while (std::getline(in, line_text)) {
    ++line;
    const auto hash = line_text.find('#');
    if (hash != std::string::npos) line_text.resize(hash);
    std::istringstream ls(line_text);
    std::string keyword;
    if (!(ls >> keyword)) continue;
    std::vector<std::string> tokens;
    for (std::string t; ls >> t;) tokens.push_back(t);
    const std::string where = "line " + std::to_string(line);
    if (keyword == "v" || keyword == "vt") {
      const size_t need = keyword == "v" ? 3 : 2;
      if (tokens.size() < need)
        throw InputError(path, where + ": too few numbers for '" + keyword + "'");
      std::vector<double> values;
      for (const auto& t : tokens) {
        double x;
        if (!ParseDouble(t, &x)) throw InputError(path, where + ": '" + t + "' is not a number");
        values.push_back(x);
      }
      if (keyword == "v") {
        const Eigen::Vector3d p(values[0], values[1], values[2]);
        CheckVertex(path, where, p);
        raw.vertices.push_back(p);
      } else {
        if (!std::isfinite(values[0]) || !std::isfinite(values[1]))
          throw InputError(path, where + ": texture coordinate is not finite");
        raw.uvs.emplace_back(values[0], values[1]);
      }
    } else if (keyword == "f") {
      if (tokens.size() < 3) throw InputError(path, where + ": a face needs at least 3 corners");
      std::vector<int> corners, corner_uvs;
      for (const auto& t : tokens) {
        const auto slash = t.find('/');
        long long v = 0, vt = 0;
        if (!ParseIndex(t.substr(0, slash), &v))
          throw InputError(path, where + ": bad face corner '" + t + "'");
        corners.push_back(ObjIndex(path, line, v, raw.vertices.size(), "vertex"));
        if (slash != std::string::npos && slash + 1 < t.size() && t[slash + 1] != '/') {
          const auto slash2 = t.find('/', slash + 1);
          const std::string uv = t.substr(
              slash + 1, slash2 == std::string::npos ? std::string::npos : slash2 - slash - 1);
          if (!ParseIndex(uv, &vt)) throw InputError(path, where + ": bad face corner '" + t + "'");
          corner_uvs.push_back(ObjIndex(path, line, vt, raw.uvs.size(), "texture coordinate"));
        }
      }
      if (!corner_uvs.empty() && corner_uvs.size() != corners.size())
        throw InputError(path, where + ": some corners of the face have texture coordinates");
      (corner_uvs.empty() ? any_face_without_uv : any_face_uv) = true;
      for (size_t k = 1; k + 1 < corners.size(); ++k) {  // a fan, as OpenMesh triangulates
        raw.faces.push_back({corners[0], corners[k], corners[k + 1]});
        if (!corner_uvs.empty())
          raw.face_uvs.push_back({corner_uvs[0], corner_uvs[k], corner_uvs[k + 1]});
      }
    } else if (keyword != "vn" && keyword != "vp" && keyword != "g" && keyword != "o" &&
               keyword != "s" && keyword != "usemtl" && keyword != "mtllib" && keyword != "l") {
      throw InputError(path, where + ": unknown OBJ keyword '" + keyword + "'");
    }
  }
  if (any_face_uv && any_face_without_uv)
    throw InputError(path, "some faces have texture coordinates and others do not");
  return raw;
}

// ---- PLY ----

struct PlyProperty {
  std::string name;
  std::string type;        // scalar type, or the item type of a list
  std::string count_type;  // non-empty for a list
};
struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

int TypeSize(const std::string& type) {
  static const std::map<std::string, int> sizes = {
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  return it == sizes.end() ? 0 : it->second;
}

// Reads values one at a time from the body, in ASCII or binary, never past its end.
class PlyBody {
 public:
  PlyBody(const std::string& path, const std::string& data, size_t offset, int format)
      : path_(path), data_(data), pos_(offset), format_(format) {}

  double Read(const std::string& type, const std::string& where) {
    if (format_ == 0) return ReadAscii(where);
    const int size = TypeSize(type);
    if (pos_ + size > data_.size()) throw InputError(path_, where + ": file ends early");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, size);
    pos_ += size;
    if (format_ == 2) std::reverse(b, b + size);  // big-endian file on a little-endian host
    if (type == "char" || type == "int8") return static_cast<int8_t>(b[0]);
    if (type == "uchar" || type == "uint8") return b[0];
    if (size == 2) {
      uint16_t u;
      std::memcpy(&u, b, 2);
      return (type == "short" || type == "int16") ? static_cast<int16_t>(u) : u;
    }
    if (type == "float" || type == "float32") {
      float f;
      std::memcpy(&f, b, 4);
      return f;
    }
    if (size == 4) {
      uint32_t u;
      std::memcpy(&u, b, 4);
      return (type == "int" || type == "int32") ? static_cast<int32_t>(u) : u;
    }
    double d;
    std::memcpy(&d, b, 8);
    return d;
  }
  size_t Remaining() const { return data_.size() - pos_; }
  size_t Position() const { return pos_; }

 private:
  double ReadAscii(const std::string& where) {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    size_t end = pos_;
    while (end < data_.size() && !std::isspace(static_cast<unsigned char>(data_[end]))) ++end;
    if (end == pos_) throw InputError(path_, where + ": file ends early");
    const std::string token = data_.substr(pos_, end - pos_);
    pos_ = end;
    double value;
    if (!ParseDouble(token, &value)) {
      throw InputError(path_, where + ": '" + token.substr(0, 40) + "' is not a number");
    }
    return value;
  }
  const std::string& path_;
  const std::string& data_;
  size_t pos_;
  int format_;  // 0 ascii, 1 little-endian, 2 big-endian
};

std::vector<PlyElement> ReadPlyHeader(const std::string& path, const std::string& data,
                                      size_t* body_offset, int* format) {
  const size_t end = data.find("end_header");
  if (data.compare(0, 3, "ply") != 0) throw InputError(path, "not a .ply file (no 'ply' magic)");
  if (end == std::string::npos) throw InputError(path, "truncated .ply header (no end_header)");
  size_t body = data.find('\n', end);
  if (body == std::string::npos) throw InputError(path, "truncated .ply header");
  *body_offset = body + 1;
  std::istringstream in(data.substr(0, end));
  std::string line;
  std::vector<PlyElement> elements;
  *format = -1;
  std::getline(in, line);  // "ply"
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string keyword;
    if (!(ls >> keyword) || keyword == "comment" || keyword == "obj_info") continue;
    std::vector<std::string> w;
    for (std::string t; ls >> t;) w.push_back(t);
    const std::string bad = "bad .ply header line '" + line.substr(0, 80) + "'";
    if (keyword == "format") {
      if (w.size() != 2) throw InputError(path, bad);
      *format = w[0] == "ascii"                  ? 0
                : w[0] == "binary_little_endian" ? 1
                : w[0] == "binary_big_endian"    ? 2
                                                 : -2;
      if (*format < 0) throw InputError(path, "unknown .ply format '" + w[0] + "'");
    } else if (keyword == "element") {
      long long count = -1;
      if (w.size() != 2 || !ParseIndex(w[1], &count) || count < 0) throw InputError(path, bad);
      elements.push_back({w[0], count, {}});
    } else if (keyword == "property") {
      if (elements.empty()) throw InputError(path, "property before any element: " + line);
      PlyProperty prop;
      if (w.size() == 4 && w[0] == "list") {
        prop = {w[3], w[2], w[1]};
        if (TypeSize(prop.count_type) == 0) throw InputError(path, bad);
      } else if (w.size() == 2) {
        prop = {w[1], w[0], ""};
      } else {
        throw InputError(path, bad);
      }
      if (TypeSize(prop.type) == 0) throw InputError(path, "unknown .ply type in '" + line + "'");
      elements.back().properties.push_back(prop);
    } else {
      throw InputError(path, bad);
    }
  }
  if (*format < 0) throw InputError(path, ".ply header has no format line");
  // Every row takes at least one byte (ASCII: a digit and a separator per value), so a count
  // beyond the bytes left is a corrupt header, refused before anything is allocated.
  uint64_t min_bytes = 0;
  const uint64_t available = data.size() - *body_offset;
  for (const auto& e : elements) {
    uint64_t row = 0;
    for (const auto& p : e.properties)
      row += *format == 0 ? 2 : (p.count_type.empty() ? TypeSize(p.type) : TypeSize(p.count_type));
    if (row > 0 && static_cast<uint64_t>(e.count) > available / row) {
      throw InputError(path, "element '" + e.name + "' claims " + std::to_string(e.count) +
                                 " rows, more than the file's " + std::to_string(available) +
                                 " bytes can hold");
    }
    min_bytes += row * static_cast<uint64_t>(e.count);
  }
  if (min_bytes > available) throw InputError(path, "truncated: the header needs more bytes");
  return elements;
}

RawMesh ReadPly(const std::string& path, const std::string& data) {
  size_t offset = 0;
  int format = 0;
  const std::vector<PlyElement> elements = ReadPlyHeader(path, data, &offset, &format);
  PlyBody body(path, data, offset, format);
  RawMesh raw;
  for (const auto& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    std::map<std::string, int> column;
    for (size_t k = 0; k < e.properties.size(); ++k) column[e.properties[k].name] = k;
    auto find = [&](std::initializer_list<const char*> names) {
      for (const char* n : names)
        if (column.count(n)) return column[n];
      return -1;
    };
    const int cx = find({"x"}), cy = find({"y"}), cz = find({"z"});
    const int cu = find({"u", "s", "texture_u", "texture_s"});
    const int cv = find({"v", "t", "texture_v", "texture_t"});
    const int ci = find({"vertex_indices", "vertex_index"});
    if (is_vertex && (cx < 0 || cy < 0 || cz < 0))
      throw InputError(path, "element 'vertex' lacks x, y or z");
    if (is_face && (ci < 0 || e.properties[ci].count_type.empty()))
      throw InputError(path, "element 'face' has no vertex_indices list");
    std::vector<double> row(e.properties.size());
    for (int64_t r = 0; r < e.count; ++r) {
      const std::string where = "element '" + e.name + "' row " + std::to_string(r);
      std::vector<long long> indices;
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        if (p.count_type.empty()) {
          row[k] = body.Read(p.type, where);
          continue;
        }
        const double n = body.Read(p.count_type, where);
        if (!(n >= 0 && n <= 1e6 && n == std::floor(n)))
          throw InputError(path, where + ": bad list length");
        for (int i = 0; i < static_cast<int>(n); ++i) {
          const double value = body.Read(p.type, where);
          if (static_cast<int>(k) == ci) {
            if (value != std::floor(value) || !(std::abs(value) < 2147483647.0))
              throw InputError(path, where + ": vertex index is not an integer");
            indices.push_back(static_cast<long long>(value));
          }
        }
      }
      if (is_vertex) {
        const Eigen::Vector3d p(row[cx], row[cy], row[cz]);
        CheckVertex(path, where, p);
        raw.vertices.push_back(p);
        if (cu >= 0 && cv >= 0) raw.vertex_uvs.emplace_back(row[cu], row[cv]);
      } else if (is_face) {
        if (indices.size() < 3) throw InputError(path, where + ": a face needs 3 corners");
        for (long long index : indices) {
          if (index < 0 || index >= static_cast<long long>(raw.vertices.size()))
            throw InputError(path, where + ": vertex index " + std::to_string(index) +
                                       " is out of range (" + std::to_string(raw.vertices.size()) +
                                       " vertices)");
        }
        for (size_t k = 1; k + 1 < indices.size(); ++k)
          raw.faces.push_back({static_cast<int>(indices[0]), static_cast<int>(indices[k]),
                               static_cast<int>(indices[k + 1])});
      }
    }
  }
  for (const auto& uv : raw.vertex_uvs)
    if (!uv.allFinite()) throw InputError(path, "a texture coordinate is not finite");
  return raw;
}

// Faces OpenMesh would have dropped: repeated corners, a directed edge used twice (a flipped or
// duplicated face) or an edge shared by more than two faces. Refused, never silently removed.
void CheckFaces(const std::string& path, const RawMesh& raw) {
  std::map<std::pair<int, int>, int> directed, undirected;
  for (size_t f = 0; f < raw.faces.size(); ++f) {
    const auto& face = raw.faces[f];
    const std::string where = "face " + std::to_string(f);
    if (face[0] == face[1] || face[1] == face[2] || face[0] == face[2])
      throw InputError(path, where + " repeats a vertex");
    for (int k = 0; k < 3; ++k) {
      const int a = face[k], b = face[(k + 1) % 3];
      if (++directed[{a, b}] > 1 || ++undirected[{std::min(a, b), std::max(a, b)}] > 2) {
        throw InputError(path, where + " makes edge (" + std::to_string(a) + ", " +
                                   std::to_string(b) +
                                   ") non-manifold (shared by more than two faces, or two faces "
                                   "of opposite orientation)");
      }
    }
  }
}

}  // namespace

TriMesh ReadMesh(const std::string& path) {
  RequireFile(path, "mesh");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext != ".obj" && ext != ".ply") throw InputError(path, "mesh must be .obj or .ply");
  const bool is_ply = ext == ".ply";
  const std::string data = ReadText(path);
  RawMesh raw = is_ply ? ReadPly(path, data) : ReadObj(path, data);
  if (raw.vertices.empty() || raw.faces.empty()) throw InputError(path, "mesh has no faces");
  CheckFaces(path, raw);
  TriMesh mesh;
  mesh.vertices.resize(raw.vertices.size(), 3);
  for (size_t i = 0; i < raw.vertices.size(); ++i) mesh.vertices.row(i) = raw.vertices[i];
  mesh.faces.resize(raw.faces.size(), 3);
  for (size_t f = 0; f < raw.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) mesh.faces(f, k) = raw.faces[f][k];
  // UVs deduplicated by value in face-corner order (as the OpenMesh-based reader did).
  const bool face_uv = !raw.face_uvs.empty(), vertex_uv = !raw.vertex_uvs.empty();
  if (!face_uv && !vertex_uv) return mesh;
  std::map<std::pair<double, double>, int> uv_index;
  std::vector<Eigen::Vector2d> uvs;
  mesh.face_uvs.resize(raw.faces.size(), 3);
  for (size_t f = 0; f < raw.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d t =
          face_uv ? raw.uvs[raw.face_uvs[f][k]] : raw.vertex_uvs[raw.faces[f][k]];
      const auto inserted =
          uv_index.emplace(std::make_pair(t[0], t[1]), static_cast<int>(uvs.size()));
      if (inserted.second) uvs.push_back(t);
      mesh.face_uvs(f, k) = inserted.first->second;
    }
  mesh.uvs.resize(uvs.size(), 2);
  for (size_t i = 0; i < uvs.size(); ++i) mesh.uvs.row(i) = uvs[i].transpose();
  return mesh;
}

}  // namespace gh
