#include "base/image.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>

#include "base/error.h"
#include "base/fileio.h"

namespace gh {

namespace OIIO_ns = OIIO;

namespace {
// Header sizes are checked before any pixel buffer is allocated: sane limits, and for PNG (deflate
// compresses at most ~1032:1) the file's size, so a 100000 x 100000 header is a clear error.
constexpr int64_t kMaxImageSide = 32768;
constexpr int64_t kMaxImageValues = int64_t{1} << 28;

// OpenEXR allocates (and clears) each header attribute at its declared size before reading it: a
// 400-byte file declaring a 1.8 GB attribute took over a minute (found by fuzz_exr). Each size is
// checked against the bytes left in the file first; other damage is left to OpenEXR.
void CheckExrAttributeSizes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char head[8];
  if (!in.read(reinterpret_cast<char*>(head), 8) || std::memcmp(head, "\x76\x2f\x31\x01", 4) != 0)
    return;
  std::error_code ec;
  const auto file_bytes = static_cast<int64_t>(fs::file_size(path, ec));
  if (ec) return;
  const bool multipart = head[5] & 0x10;  // version flag 0x1000
  auto read_name = [&](std::string* s) {
    return static_cast<bool>(std::getline(in, *s, '\0')) && s->size() < 256;
  };
  std::string name, type;
  for (int attributes = 0; attributes < 100000; ++attributes) {
    if (!read_name(&name)) return;
    if (name.empty()) {  // end of a part's header; a multi-part file ends with an empty one
      if (!multipart || in.peek() == 0 || !in) return;
      continue;
    }
    unsigned char size_bytes[4];
    if (!read_name(&type) || !in.read(reinterpret_cast<char*>(size_bytes), 4)) return;
    const int64_t size =
        static_cast<int32_t>(size_bytes[0] | size_bytes[1] << 8 | size_bytes[2] << 16 |
                             static_cast<uint32_t>(size_bytes[3]) << 24);
    const int64_t left = file_bytes - static_cast<int64_t>(in.tellg());
    if (size < 0 || size > left) {
      throw InputError(path, "EXR header attribute '" + name + "' claims " + std::to_string(size) +
                                 " bytes, " + std::to_string(left) +
                                 " are left in the file (truncated or corrupt)");
    }
    in.seekg(size, std::ios::cur);
  }
}

std::unique_ptr<OIIO_ns::ImageInput> OpenImage(const std::string& path, const char* what) {
  RequireFile(path, what);
  CheckExrAttributeSizes(path);
  auto in = OIIO_ns::ImageInput::open(path);
  if (!in) throw InputError(path, "cannot read image (" + OIIO_ns::geterror() + ")");
  const OIIO_ns::ImageSpec& spec = in->spec();
  const int64_t w = spec.width, h = spec.height, c = spec.nchannels;
  if (w <= 0 || h <= 0 || c <= 0) throw InputError(path, "image has no pixels");
  const std::string size =
      std::to_string(w) + " x " + std::to_string(h) + " x " + std::to_string(c);
  if (w > kMaxImageSide || h > kMaxImageSide || c > 16 || w * h * c > kMaxImageValues) {
    throw InputError(path, "image header claims " + size + " values, more than this tool reads");
  }
  std::error_code ec;
  const uintmax_t file_bytes = fs::file_size(path, ec);
  const int64_t raw_bytes = w * h * c * static_cast<int64_t>(spec.format.size());
  if (!ec && std::string(in->format_name()) == "png" &&
      static_cast<uintmax_t>(raw_bytes) > 1100 * file_bytes + 65536) {
    throw InputError(path, "image header claims " + size + " pixels, too many for a " +
                               std::to_string(file_bytes) + "-byte file (truncated or corrupt)");
  }
  return in;
}
}  // namespace

void CheckImageHeader(const std::string& path) { OpenImage(path, "image")->close(); }

Image ReadImage(const std::string& path) {
  auto in = OpenImage(path, "image");
  const OIIO_ns::ImageSpec& spec = in->spec();
  Image image(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO_ns::TypeDesc::FLOAT, image.data.data())) {
    throw InputError(path, "corrupt image (" + in->geterror() + ")");
  }
  in->close();
  for (float v : image.data) {
    if (!std::isfinite(v)) throw InputError(path, "image contains NaN or infinite values");
  }
  return image;
}

LabelImage ReadLabelImage(const std::string& path) {
  auto in = OpenImage(path, "label image");
  const OIIO_ns::ImageSpec& spec = in->spec();
  if (spec.nchannels != 1) {
    throw InputError(path, "expected a single-channel label image, got " +
                               std::to_string(spec.nchannels) + " channels");
  }
  if (spec.format != OIIO_ns::TypeDesc::UINT8) {
    throw InputError(path,
                     "expected an 8-bit label image, got " + std::string(spec.format.c_str()));
  }
  LabelImage image(spec.width, spec.height);
  if (!in->read_image(0, 0, 0, 1, OIIO_ns::TypeDesc::UINT8, image.data.data())) {
    throw InputError(path, "corrupt image (" + in->geterror() + ")");
  }
  in->close();
  return image;
}

namespace {
bool IsExr(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".exr";
}
}  // namespace

namespace {
// Encodes into memory (OpenImageIO's writers do not all notice a failed write), then writes the
// bytes with every write checked.
void EncodeAndWrite(const std::string& path, const OIIO_ns::ImageSpec& spec, OIIO_ns::TypeDesc type,
                    const void* pixels) {
  auto out = OIIO_ns::ImageOutput::create(path);
  if (!out) {
    throw Error("cannot create image writer for " + path + " (" + OIIO_ns::geterror() + ")");
  }
  if (!out->supports("ioproxy"))
    throw Error("image writer for " + path + " cannot write to memory");
  std::vector<unsigned char> buffer;
  OIIO_ns::Filesystem::IOVecOutput proxy(buffer);
  if (!out->set_ioproxy(&proxy) || !out->open(path, spec) || !out->write_image(type, pixels) ||
      !out->close()) {
    throw Error("cannot encode " + path + ": " + out->geterror());
  }
  WriteBytesAtomic(path, std::string(buffer.begin(), buffer.end()));
}
}  // namespace

void WriteImage(const std::string& path, const Image& image) {
  if (image.empty() || image.data.size() != size_t(image.width) * image.height * image.channels) {
    throw Error("WriteImage: empty or inconsistent image for " + path);
  }
  const bool exr = IsExr(path);
  OIIO_ns::ImageSpec spec(image.width, image.height, image.channels,
                          exr ? OIIO_ns::TypeDesc::FLOAT : OIIO_ns::TypeDesc::UINT8);
  if (exr) {
    EncodeAndWrite(path, spec, OIIO_ns::TypeDesc::FLOAT, image.data.data());
    return;
  }
  std::vector<uint8_t> bytes(image.data.size());
  for (size_t i = 0; i < bytes.size(); ++i) {
    const float v = std::isfinite(image.data[i]) ? std::clamp(image.data[i], 0.0f, 1.0f) : 0.0f;
    bytes[i] = static_cast<uint8_t>(std::lround(v * 255.0f));
  }
  EncodeAndWrite(path, spec, OIIO_ns::TypeDesc::UINT8, bytes.data());
}

void WriteLabelImage(const std::string& path, const LabelImage& image) {
  if (image.data.empty() || image.data.size() != size_t(image.width) * image.height) {
    throw Error("WriteLabelImage: empty or inconsistent image for " + path);
  }
  OIIO_ns::ImageSpec spec(image.width, image.height, 1, OIIO_ns::TypeDesc::UINT8);
  EncodeAndWrite(path, spec, OIIO_ns::TypeDesc::UINT8, image.data.data());
}

Image MakeGrid(const std::vector<Image>& cells, int cols, int pad, float pad_value) {
  if (cells.empty()) throw Error("MakeGrid: no cells");
  const int w = cells[0].width, h = cells[0].height, c = cells[0].channels;
  for (const auto& cell : cells) {
    if (cell.width != w || cell.height != h || cell.channels != c) {
      throw Error("MakeGrid: cells differ in size or channels");
    }
  }
  cols = std::max(1, std::min<int>(cols, cells.size()));
  const int rows = (static_cast<int>(cells.size()) + cols - 1) / cols;
  Image grid(cols * w + (cols + 1) * pad, rows * h + (rows + 1) * pad, c, pad_value);
  for (size_t i = 0; i < cells.size(); ++i) {
    const int gr = static_cast<int>(i) / cols, gc = static_cast<int>(i) % cols;
    const int y0 = pad + gr * (h + pad), x0 = pad + gc * (w + pad);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < c; ++k) grid.at(y0 + y, x0 + x, k) = cells[i].at(y, x, k);
  }
  return grid;
}

Image ResizeBilinear(const Image& image, int width, int height) {
  Image out(width, height, image.channels);
  for (int y = 0; y < height; ++y) {
    const double sy = std::clamp((y + 0.5) * image.height / height - 0.5, 0.0, image.height - 1.0);
    const int y0 = static_cast<int>(sy), y1 = std::min(y0 + 1, image.height - 1);
    const double fy = sy - y0;
    for (int x = 0; x < width; ++x) {
      const double sx = std::clamp((x + 0.5) * image.width / width - 0.5, 0.0, image.width - 1.0);
      const int x0 = static_cast<int>(sx), x1 = std::min(x0 + 1, image.width - 1);
      const double fx = sx - x0;
      for (int k = 0; k < image.channels; ++k) {
        const double a = image.at(y0, x0, k) * (1 - fx) + image.at(y0, x1, k) * fx;
        const double b = image.at(y1, x0, k) * (1 - fx) + image.at(y1, x1, k) * fx;
        out.at(y, x, k) = static_cast<float>(a * (1 - fy) + b * fy);
      }
    }
  }
  return out;
}

Image ColorizeSegmentation(const LabelImage& seg) {
  static const float kColors[3][3] = {
      {1.0f, 1.0f, 1.0f}, {0.55f, 0.65f, 0.85f}, {0.95f, 0.55f, 0.15f}};
  Image out(seg.width, seg.height, 3);
  for (int y = 0; y < seg.height; ++y)
    for (int x = 0; x < seg.width; ++x) {
      const int label = std::min<int>(seg.at(y, x), 2);
      for (int k = 0; k < 3; ++k) out.at(y, x, k) = kColors[label][k];
    }
  return out;
}

Image LabelToImage(const LabelImage& labels, float scale) {
  Image out(labels.width, labels.height, 1);
  for (size_t i = 0; i < labels.data.size(); ++i) out.data[i] = labels.data[i] / scale;
  return out;
}

double MaskIou(const LabelImage& a, const LabelImage& b) {
  if (a.width != b.width || a.height != b.height || a.data.empty()) {
    throw Error("MaskIou: label images differ in size");
  }
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    const bool p = a.data[i] > 127, q = b.data[i] > 127;
    inter += p && q;
    uni += p || q;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

}  // namespace gh
