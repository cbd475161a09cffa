#pragma once
// Images through OpenImageIO: 8-bit PNG (RGB, RGBA, single channel labels) and float EXR.
// In memory an image is float, interleaved, row-major, row 0 at the top; 8-bit files map to [0, 1].
#include <cstdint>
#include <string>
#include <vector>

namespace gh {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> data;  // height * width * channels, interleaved

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), data(static_cast<size_t>(w) * h * c, fill) {}
  float& at(int row, int col, int ch) {
    return data[(static_cast<size_t>(row) * width + col) * channels + ch];
  }
  float at(int row, int col, int ch) const {
    return data[(static_cast<size_t>(row) * width + col) * channels + ch];
  }
  bool empty() const { return data.empty(); }
};

// 8-bit single-channel labels (segmentation 0/1/2, masks 0/255).
struct LabelImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> data;  // height * width

  LabelImage() = default;
  LabelImage(int w, int h, uint8_t fill = 0)
      : width(w), height(h), data(static_cast<size_t>(w) * h, fill) {}
  uint8_t& at(int row, int col) { return data[static_cast<size_t>(row) * width + col]; }
  uint8_t at(int row, int col) const { return data[static_cast<size_t>(row) * width + col]; }
};

// Reads any image OpenImageIO reads; 8-bit data scaled to [0, 1]. Throws InputError when missing,
// unreadable or corrupt, naming the path.
Image ReadImage(const std::string& path);
// Opens the file and checks its header (readable, sane size for its file size) without decoding
// the pixels: the fast up-front check of a data set.
void CheckImageHeader(const std::string& path);
// Reads an 8-bit single-channel image exactly (no scaling). Throws InputError if it is not one.
LabelImage ReadLabelImage(const std::string& path);

// Writes 8-bit PNG (values clamped to [0, 1] and rounded) or, for .exr, float. Atomic.
void WriteImage(const std::string& path, const Image& image);
void WriteLabelImage(const std::string& path, const LabelImage& image);  // atomic 8-bit PNG

// Grid of equally sized images (cols per row), `pad` pixels of `pad_value` between cells.
Image MakeGrid(const std::vector<Image>& cells, int cols, int pad = 2, float pad_value = 1.0f);
// Nearest-free box/bilinear resize for previews.
Image ResizeBilinear(const Image& image, int width, int height);
// Colour-codes a 0/1/2 segmentation: background white, face blue-grey, hair orange.
Image ColorizeSegmentation(const LabelImage& seg);
// Converts a label image to a 1-channel float image (label / scale).
Image LabelToImage(const LabelImage& labels, float scale);
// Intersection over union of two binary masks (pixel > 127) of one size; 1 when both are empty.
// The one mask IoU of the project: the fidelity metric's and the hair fit's.
double MaskIou(const LabelImage& a, const LabelImage& b);

}  // namespace gh
