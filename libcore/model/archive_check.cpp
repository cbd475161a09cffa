#include "model/archive_check.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <regex>
#include <set>
#include <string_view>
#include <utility>

#include "base/error.h"

namespace gh::model {

namespace {

uint64_t Le(const std::string& b, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<uint64_t>(static_cast<uint8_t>(b[at + i])) << (8 * i);
  return v;
}

[[noreturn]] void Corrupt(const std::string& path, const std::string& why) {
  throw InputError(path, "corrupt snapshot (" + why + ")");
}

// Walks one pickle opcode by opcode (the protocol-2 subset LibTorch's pickler writes) and
// collects the "module name" of every GLOBAL. Unknown opcodes, arguments past the end, or bytes
// after STOP are refused.
std::vector<std::string> PickleGlobals(const std::string& path, const std::string& record,
                                       const char* data, size_t size) {
  std::vector<std::string> globals;
  const auto fail = [&](size_t at, const std::string& why) {
    Corrupt(path, "pickle " + record + " at byte " + std::to_string(at) + ": " + why);
  };
  size_t p = 0;
  const auto need = [&](size_t at, uint64_t n) {
    if (n > size - at) fail(at, "argument runs past the end");
  };
  const auto length = [&](size_t at, int bytes) {
    need(at, bytes);
    uint64_t n = 0;
    for (int i = 0; i < bytes; ++i)
      n |= static_cast<uint64_t>(static_cast<uint8_t>(data[at + i])) << (8 * i);
    return n;
  };
  const auto line = [&](size_t* at) {
    std::string text;
    while (*at < size && data[*at] != '\n') {
      if (text.size() >= 256) fail(*at, "GLOBAL name too long");
      text += data[(*at)++];
    }
    if (*at >= size) fail(*at, "GLOBAL name runs past the end");
    ++*at;
    return text;
  };
  // Opcodes by their argument: none, a fixed number of bytes, or a length prefix of 4 or 1 bytes.
  const std::string_view no_argument(")}](t\x85\x86\x87usbRQ\x88\x89Nae\x81");
  const std::string_view bytes1("\x80Kqh"), bytes2("M"), bytes4("Jrj"), bytes8("G");
  const std::string_view prefixed4("XB"), prefixed1("C\x8a");
  while (p < size) {
    const size_t at = p;
    const char op = data[p++];
    const auto in = [op](std::string_view set) { return set.find(op) != std::string_view::npos; };
    size_t argument = 0;
    if (in(bytes1) || in(bytes2) || in(bytes4) || in(bytes8)) {
      argument = in(bytes1) ? 1 : in(bytes2) ? 2 : in(bytes4) ? 4 : 8;
    } else if (in(prefixed4) || in(prefixed1)) {
      const int prefix = in(prefixed4) ? 4 : 1;
      argument = length(p, prefix);
      p += prefix;
    } else if (op == 'c') {
      const std::string module = line(&p);
      globals.push_back(module + " " + line(&p));
    } else if (op == '.') {
      if (p != size) fail(at, "bytes after STOP");
      return globals;
    } else if (!in(no_argument)) {
      static const char* hex = "0123456789abcdef";
      const auto code = static_cast<uint8_t>(op);
      fail(at, std::string("unexpected opcode 0x") + hex[code >> 4] + hex[code & 15]);
    }
    need(p, argument);
    p += argument;
  }
  Corrupt(path, "pickle " + record + " ends without STOP");
}

bool KnownGlobal(const std::string& g) {
  static const std::set<std::string> known = {
      "collections OrderedDict",          "torch._utils _rebuild_tensor_v2",
      "torch.jit._pickle build_intlist",  "torch.jit._pickle build_doublelist",
      "torch.jit._pickle build_boollist", "torch.jit._pickle build_tensorlist"};
  static const std::regex storage(
      R"(torch (Float|Double|Half|BFloat16|Long|Int|Short|Char|Byte|Bool)Storage)");
  return known.count(g) > 0 || std::regex_match(g, storage);
}

bool IsIdentifier(const std::string& s, size_t begin, size_t end) {
  if (begin >= end || end - begin > 256) return false;
  for (size_t i = begin; i < end; ++i) {
    const char c = s[i];
    const bool letter = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!letter && !(i > begin && c >= '0' && c <= '9')) return false;
  }
  return true;
}

bool StartsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

// `  __parameters__ = ["weight", "bias", ]` (or __buffers__). Parsed by hand: std::regex
// recurses per repetition and would overflow on a long line.
bool IsNameList(const std::string& line) {
  size_t p;
  if (StartsWith(line, "  __parameters__ = [")) {
    p = 20;
  } else if (StartsWith(line, "  __buffers__ = [")) {
    p = 17;
  } else {
    return false;
  }
  while (p < line.size() && line[p] == '"') {
    const size_t close = line.find('"', p + 1);
    if (close == std::string::npos || !IsIdentifier(line, p + 1, close) ||
        line.compare(close, 3, "\", ") != 0)
      return false;
    p = close + 3;
  }
  return p + 1 == line.size() && line[p] == ']';
}

// A class file's attribute type: a plain type, Optional/List of one, or a module class of the
// archive (returned in *module).
bool IsKnownType(const std::string& type, std::string* module) {
  static const std::set<std::string> plain = {"Tensor", "int", "float", "bool", "str"};
  if (plain.count(type)) return true;
  for (const std::string wrapper : {"Optional[", "List["}) {
    if (StartsWith(type, wrapper) && type.back() == ']')
      return plain.count(type.substr(wrapper.size(), type.size() - wrapper.size() - 1)) > 0;
  }
  const std::string suffix = ".Module";
  if (!StartsWith(type, "__torch__") || type.size() < 9 + suffix.size() ||
      type.compare(type.size() - suffix.size(), suffix.size(), suffix) != 0)
    return false;
  for (size_t p = 9; p < type.size() - suffix.size();) {  // (.identifier)*
    const size_t next = std::min(type.find('.', p + 1), type.size() - suffix.size());
    if (type[p] != '.' || !IsIdentifier(type, p + 1, next)) return false;
    p = next;
  }
  *module = type;
  return true;
}

// The module classes a class file references; refuses any line outside the grammar
// `class Module(Module):`, name lists, and `  name : Type` attribute lines.
std::vector<std::string> ClassReferences(const std::string& path, const std::string& record,
                                         const std::string& text) {
  if (!StartsWith(text, "class Module(Module):\n"))
    Corrupt(path, "class file " + record + " does not declare a module");
  std::vector<std::string> references;
  size_t start = 0;
  for (int number = 1; start < text.size(); ++number) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    bool ok = line.empty() || number == 1 || IsNameList(line);
    const size_t colon = line.find(" : ");
    if (!ok && StartsWith(line, "  ") && colon != std::string::npos &&
        IsIdentifier(line, 2, colon)) {
      std::string module;
      ok = IsKnownType(line.substr(colon + 3), &module);
      if (!module.empty()) references.push_back(module);
    }
    if (!ok) {
      Corrupt(path, "class file " + record + " line " + std::to_string(number) +
                        " is not a module declaration");
    }
  }
  return references;
}

// Inflates a raw deflate stream that must give exactly `size` bytes.
std::string Inflate(const std::string& path, const std::string& name, const char* data,
                    size_t compressed, size_t size) {
  // Deflate expands at most ~1032:1; a class file of ours is a few kB.
  constexpr size_t kMaxInflated = 64u << 20;
  if (size > kMaxInflated || size > compressed * 1032 + 64)
    Corrupt(path, "deflated record " + name + " claims " + std::to_string(size) + " bytes");
  std::string out(size, '\0');
  z_stream z{};
  if (inflateInit2(&z, -MAX_WBITS) != Z_OK) Corrupt(path, "cannot inflate record " + name);
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data));
  z.avail_in = static_cast<uInt>(compressed);
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(size);
  const int rc = inflate(&z, Z_FINISH);
  const bool whole = rc == Z_STREAM_END && z.avail_out == 0;
  inflateEnd(&z);
  if (!whole) Corrupt(path, "deflated record " + name + " does not inflate to its size");
  return out;
}

}  // namespace

std::string RecordBytes(const std::string& file, const ZipRecord& record) {
  return record.deflated ? record.inflated : file.substr(record.offset, record.size);
}

uint32_t Crc32(const unsigned char* data, size_t size) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
      t[i] = c;
    }
    return t;
  }();
  uint32_t crc = 0xffffffffu;
  for (size_t i = 0; i < size; ++i) crc = table[(crc ^ data[i]) & 0xff] ^ (crc >> 8);
  return crc ^ 0xffffffffu;
}

std::vector<ZipRecord> ReadStoredZipRecords(const std::string& path, const std::string& b,
                                            bool check_crc) {
  const auto fail = [&](const std::string& why) { Corrupt(path, why); };
  if (b.size() < 22) fail("too short for a zip archive");
  size_t eocd = std::string::npos;
  const size_t lowest = b.size() > 65557 ? b.size() - 65557 : 0;
  for (size_t p = b.size() - 22;; --p) {
    if (Le(b, p, 4) == 0x06054b50) {
      eocd = p;
      break;
    }
    if (p == lowest) break;
  }
  if (eocd == std::string::npos) fail("no zip end record");
  uint64_t entries = Le(b, eocd + 10, 2), cd_size = Le(b, eocd + 12, 4),
           cd_offset = Le(b, eocd + 16, 4);
  if ((entries == 0xffff || cd_offset == 0xffffffffu) && eocd >= 20 &&
      Le(b, eocd - 20, 4) == 0x07064b50) {
    const uint64_t z64 = Le(b, eocd - 12, 8);
    if (z64 > b.size() || b.size() - z64 < 56 || Le(b, z64, 4) != 0x06064b50)
      fail("bad zip64 end record");
    entries = Le(b, z64 + 32, 8);
    cd_size = Le(b, z64 + 40, 8);
    cd_offset = Le(b, z64 + 48, 8);
  }
  if (cd_offset > b.size() || cd_size > b.size() - cd_offset)
    fail("central directory out of bounds");
  if (entries > cd_size / 46) fail("central directory lists more entries than it holds");
  std::vector<ZipRecord> records;
  size_t p = cd_offset;
  for (uint64_t i = 0; i < entries; ++i) {
    if (p + 46 > b.size() || Le(b, p, 4) != 0x02014b50) fail("bad central directory entry");
    const uint64_t method = Le(b, p + 10, 2), crc = Le(b, p + 16, 4);
    uint64_t comp = Le(b, p + 20, 4), uncomp = Le(b, p + 24, 4), local = Le(b, p + 42, 4);
    const uint64_t name_len = Le(b, p + 28, 2), extra_len = Le(b, p + 30, 2),
                   comment_len = Le(b, p + 32, 2);
    if (p + 46 + name_len + extra_len + comment_len > b.size()) fail("bad central directory entry");
    const std::string name = b.substr(p + 46, name_len);
    // zip64 extra field: the 0xffffffff fields follow in the order uncompressed, compressed,
    // offset.
    for (size_t e = p + 46 + name_len; e + 4 <= p + 46 + name_len + extra_len;) {
      const uint64_t id = Le(b, e, 2), len = Le(b, e + 2, 2);
      if (e + 4 + len > b.size()) fail("bad zip extra field");
      if (id == 1) {
        size_t q = e + 4;
        if (uncomp == 0xffffffffu && q + 8 <= e + 4 + len) uncomp = Le(b, q, 8), q += 8;
        if (comp == 0xffffffffu && q + 8 <= e + 4 + len) comp = Le(b, q, 8), q += 8;
        if (local == 0xffffffffu && q + 8 <= e + 4 + len) local = Le(b, q, 8);
      }
      e += 4 + len;
    }
    if (local > b.size() || b.size() - local < 30 || Le(b, local, 4) != 0x04034b50)
      fail("bad local header of " + name);
    const uint64_t data = local + 30 + Le(b, local + 26, 2) + Le(b, local + 28, 2);
    if (data > b.size() || comp > b.size() - data) fail("record " + name + " runs past the end");
    ZipRecord record;
    record.name = name;
    record.offset = data;
    record.size = comp;
    record.local_header = local;
    record.directory_entry = p;
    if (method == 8) {
      record.deflated = true;
      record.inflated = Inflate(path, name, b.data() + data, comp, uncomp);
    } else if (method != 0 || comp != uncomp) {
      fail("record " + name +
           (method != 0 ? " uses an unknown compression method" : " has inconsistent sizes"));
    }
    const std::string& held = record.deflated ? record.inflated : b;
    const size_t at = record.deflated ? 0 : record.offset;
    const uint32_t actual = Crc32(reinterpret_cast<const unsigned char*>(held.data()) + at,
                                  record.deflated ? held.size() : record.size);
    if (check_crc && actual != crc) fail("CRC mismatch in record " + name);
    records.push_back(std::move(record));
    p += 46 + name_len + extra_len + comment_len;
  }
  return records;
}

void CheckModuleArchive(const std::string& path, const std::string& bytes,
                        const std::vector<ZipRecord>& records) {
  // The module classes the archive defines, and what each references.
  std::map<std::string, std::vector<std::string>> classes;
  std::vector<std::pair<std::string, std::vector<std::string>>> pickles;
  for (const ZipRecord& r : records) {
    const size_t code = r.name.find("/code/");
    const auto ends_with = [&](const std::string& suffix) {
      return r.name.size() >= suffix.size() &&
             r.name.compare(r.name.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (ends_with(".pkl")) {
      const std::string body = RecordBytes(bytes, r);
      pickles.emplace_back(r.name, PickleGlobals(path, r.name, body.data(), body.size()));
    } else if (code != std::string::npos && ends_with(".py")) {
      std::string qualified = r.name.substr(code + 6, r.name.size() - code - 9);
      for (char& c : qualified) c = c == '/' ? '.' : c;
      classes[qualified + ".Module"] = ClassReferences(path, r.name, RecordBytes(bytes, r));
    }
  }
  for (const auto& [record, globals] : pickles) {
    for (const std::string& g : globals) {
      const size_t space = g.find(' ');
      const bool module_class = g.compare(space, std::string::npos, " Module") == 0 &&
                                classes.count(g.substr(0, space) + ".Module") > 0;
      if (!module_class && !KnownGlobal(g))
        Corrupt(path, "pickle " + record + " names an unknown class '" + g + "'");
    }
  }
  // Every referenced class defined, and no cycle (Kahn's algorithm over the reference graph).
  std::map<std::string, int> pending;  // references not yet resolved, per class
  std::map<std::string, std::vector<std::string>> referenced_by;
  for (const auto& [name, references] : classes) {
    pending[name] += 0;
    for (const std::string& target : references) {
      if (classes.count(target) == 0)
        Corrupt(path, "class " + name + " references undefined class " + target);
      ++pending[name];
      referenced_by[target].push_back(name);
    }
  }
  std::vector<std::string> ready;
  for (const auto& [name, count] : pending)
    if (count == 0) ready.push_back(name);
  size_t resolved = 0;
  while (!ready.empty()) {
    const std::string name = ready.back();
    ready.pop_back();
    ++resolved;
    for (const std::string& user : referenced_by[name])
      if (--pending[user] == 0) ready.push_back(user);
  }
  if (resolved != classes.size()) Corrupt(path, "module classes reference each other in a cycle");
}

}  // namespace gh::model
