// PNG reading and writing with libpng (8-bit RGB, 8-bit gray, 16-bit gray, palette).
//
// Palette PNGs: 3DRMS `_gtr.png` label images are indexed PNGs whose pixel *indices* are class
// ids. OpenCV's imread expands them to colours; ReadPngIndices returns the indices.
// All readers throw geosem::Error "<path>: <what was wrong>"; writers are atomic (fs.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geosem/core/image.h"

namespace geosem::io {

// The largest image any reader accepts (width x height), checked from the header before the
// pixels are decoded, so that a small file declaring 16000x16000 is one line, not minutes and
// gigabytes: 2^26 pixels (8192x8192, 67 MP). Every reader, ReadPngSize and ReadPngInfo included.
inline constexpr uint64_t kMaxPngPixels = uint64_t(1) << 26;

// Any 8-bit PNG (gray, gray+alpha, RGB, RGBA, palette) as RGB; 16-bit samples are scaled to 8.
ImageRgb ReadPngRgb(const std::string& path);
void WritePngRgb(const std::string& path, const ImageRgb& image);

// An 8-bit single-channel PNG (gray) as is.
ImageGray ReadPngGray8(const std::string& path);
void WritePngGray8(const std::string& path, const ImageGray& image);

// A 16-bit single-channel PNG (KITTI disparity, 7-Scenes depth) as is.
Image<uint16_t> ReadPngGray16(const std::string& path);
void WritePngGray16(const std::string& path, const Image<uint16_t>& image);

// The palette indices of an indexed (palette) PNG; throws if the PNG is not palette or 8-bit gray.
// An 8-bit gray PNG is accepted too and its values returned as indices.
ImageGray ReadPngIndices(const std::string& path);
// Writes an indexed PNG: pixel values are palette indices; `palette` has at most 256 entries.
void WritePngPalette(const std::string& path, const ImageGray& indices, const std::vector<Rgb8>& palette);

// Reads only the header: width and height. Throws if the file is not a PNG.
void ReadPngSize(const std::string& path, int* width, int* height);

// What the header (and PLTE chunk) says about a PNG, without decoding the pixels.
struct PngInfo {
  int width = 0, height = 0;
  int bit_depth = 0;     // bits per sample: 1, 2, 4, 8 or 16
  int channels = 0;      // samples per pixel as stored (palette: 1)
  bool palette = false;  // indexed colour (colour type 3)
  bool color = false;    // RGB or palette (not gray)
  bool alpha = false;    // alpha channel or tRNS chunk
  int palette_size = 0;  // PLTE entries (palette PNGs)
};
PngInfo ReadPngInfo(const std::string& path);

// ReadPngIndices that also returns the PLTE entries (empty for a gray PNG).
ImageGray ReadPngIndices(const std::string& path, std::vector<Rgb8>* palette);

}  // namespace geosem::io
