// PNG I/O with libpng. libpng reports errors by longjmp; every setjmp lives in a function that
// holds no C++ object whose state changes between setjmp and the jump, and the message is turned
// into a geosem::Error after the jump returns.
#include "geosem/io/png.h"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"

namespace geosem::io {
namespace {

// What a read wants from the file.
enum class Want { kHeader, kRgb8, kGray8, kGray16, kIndices };

struct PngContext {
  FILE* fp = nullptr;
  char message[256] = {0};
  bool eof = false;
};

void OnError(png_structp png, png_const_charp msg) {
  auto* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx && ctx->message[0] == 0) std::snprintf(ctx->message, sizeof(ctx->message), "%s", msg ? msg : "error");
  png_longjmp(png, 1);
}

void OnWarning(png_structp, png_const_charp) {}  // e.g. "iCCP: known incorrect sRGB profile"

void OnRead(png_structp png, png_bytep data, size_t length) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  const size_t n = std::fread(data, 1, length, ctx->fp);
  if (n != length) {
    ctx->eof = true;
    png_error(png, "truncated file (unexpected end of data)");
  }
}

// The decoded result of a read. Filled inside the setjmp function through a pointer only.
struct Decoded {
  PngInfo info;
  int out_channels = 0;
  int out_bytes_per_sample = 1;
  std::vector<uint8_t> pixels;      // rows top to bottom, tightly packed
  std::vector<png_bytep> rows;
  std::vector<Rgb8> palette;
  std::string error;                // set when the decode needs a type the file does not have
};

// Returns false with ctx->message set on a libpng error. No C++ object with a destructor is
// created in this frame after setjmp.
bool DecodeWithLibpng(PngContext* ctx, Want want, Decoded* out) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, ctx, OnError, OnWarning);
  if (!png) {
    std::snprintf(ctx->message, sizeof(ctx->message), "out of memory creating the PNG reader");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    std::snprintf(ctx->message, sizeof(ctx->message), "out of memory creating the PNG reader");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_set_read_fn(png, ctx, OnRead);
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);

  const png_uint_32 width = png_get_image_width(png, info);
  const png_uint_32 height = png_get_image_height(png, info);
  const int bit_depth = png_get_bit_depth(png, info);
  const int color_type = png_get_color_type(png, info);
  out->info.width = static_cast<int>(width);
  out->info.height = static_cast<int>(height);
  out->info.bit_depth = bit_depth;
  out->info.palette = color_type == PNG_COLOR_TYPE_PALETTE;
  out->info.color = (color_type & PNG_COLOR_MASK_COLOR) != 0;
  out->info.alpha = (color_type & PNG_COLOR_MASK_ALPHA) != 0 || png_get_valid(png, info, PNG_INFO_tRNS);
  out->info.channels = png_get_channels(png, info);
  if (color_type == PNG_COLOR_TYPE_PALETTE) {
    png_colorp pal = nullptr;
    int num = 0;
    if (png_get_PLTE(png, info, &pal, &num) & PNG_INFO_PLTE) {
      out->palette.resize(static_cast<size_t>(num));
      for (int i = 0; i < num; ++i) out->palette[i] = Rgb8{pal[i].red, pal[i].green, pal[i].blue};
    }
  }
  out->info.palette_size = static_cast<int>(out->palette.size());
  // The size is checked before anything is decoded: a tiny file can declare gigapixels.
  if (static_cast<uint64_t>(width) * height > kMaxPngPixels) {
    std::snprintf(ctx->message, sizeof(ctx->message),
                  "image is %ux%u (%.0f megapixels), above geosem's limit of %.0f megapixels (e.g. 8192x8192); "
                  "refused before decoding",
                  static_cast<unsigned>(width), static_cast<unsigned>(height), double(width) * height / 1e6,
                  double(kMaxPngPixels) / 1e6);
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (want == Want::kHeader) {
    png_destroy_read_struct(&png, &info, nullptr);
    return true;
  }

  switch (want) {
    case Want::kRgb8:
      if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
      if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
      if (bit_depth == 16) png_set_scale_16(png);
      if (color_type == PNG_COLOR_TYPE_GRAY || color_type == PNG_COLOR_TYPE_GRAY_ALPHA) png_set_gray_to_rgb(png);
      // Alpha channels and tRNS transparency (which palette expansion turns into alpha) are dropped.
      if ((color_type & PNG_COLOR_MASK_ALPHA) || png_get_valid(png, info, PNG_INFO_tRNS)) png_set_strip_alpha(png);
      out->out_channels = 3;
      break;
    case Want::kGray8:
      if (color_type != PNG_COLOR_TYPE_GRAY || bit_depth > 8) {
        std::snprintf(ctx->message, sizeof(ctx->message),
                      "expected an 8-bit gray PNG, found %d-bit %s", bit_depth,
                      color_type == PNG_COLOR_TYPE_GRAY ? "gray" : color_type == PNG_COLOR_TYPE_PALETTE ? "palette" :
                      color_type == PNG_COLOR_TYPE_RGB ? "RGB" : color_type == PNG_COLOR_TYPE_RGBA ? "RGBA" : "gray+alpha");
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
      }
      if (bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
      out->out_channels = 1;
      break;
    case Want::kGray16:
      if (color_type != PNG_COLOR_TYPE_GRAY || bit_depth != 16) {
        std::snprintf(ctx->message, sizeof(ctx->message),
                      "expected a 16-bit gray PNG, found %d-bit %s", bit_depth,
                      color_type == PNG_COLOR_TYPE_GRAY ? "gray" : color_type == PNG_COLOR_TYPE_PALETTE ? "palette" :
                      color_type == PNG_COLOR_TYPE_RGB ? "RGB" : color_type == PNG_COLOR_TYPE_RGBA ? "RGBA" : "gray+alpha");
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
      }
      {
        const uint16_t probe = 1;
        uint8_t first = 0;
        std::memcpy(&first, &probe, 1);
        if (first == 1) png_set_swap(png);  // PNG is big-endian; host is little-endian
      }
      out->out_channels = 1;
      out->out_bytes_per_sample = 2;
      break;
    case Want::kIndices:
      if (!(color_type == PNG_COLOR_TYPE_PALETTE || (color_type == PNG_COLOR_TYPE_GRAY && bit_depth == 8))) {
        std::snprintf(ctx->message, sizeof(ctx->message),
                      "expected a palette (indexed) PNG or an 8-bit gray PNG of ids, found %d-bit %s", bit_depth,
                      color_type == PNG_COLOR_TYPE_GRAY ? "gray" :
                      color_type == PNG_COLOR_TYPE_RGB ? "RGB" : color_type == PNG_COLOR_TYPE_RGBA ? "RGBA" : "gray+alpha");
        png_destroy_read_struct(&png, &info, nullptr);
        return false;
      }
      if (bit_depth < 8) png_set_packing(png);  // one index per byte
      out->out_channels = 1;
      break;
    case Want::kHeader:
      break;
  }
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const size_t rowbytes = png_get_rowbytes(png, info);
  const size_t expect = static_cast<size_t>(width) * out->out_channels * out->out_bytes_per_sample;
  if (rowbytes != expect) {
    std::snprintf(ctx->message, sizeof(ctx->message), "unexpected row size %zu after conversion (expected %zu)",
                  rowbytes, expect);
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (static_cast<uint64_t>(width) * height > (uint64_t(1) << 28)) {
    std::snprintf(ctx->message, sizeof(ctx->message), "image of %ux%u pixels is too large",
                  static_cast<unsigned>(width), static_cast<unsigned>(height));
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  out->pixels.resize(rowbytes * height);
  out->rows.resize(height);
  for (png_uint_32 y = 0; y < height; ++y) out->rows[y] = out->pixels.data() + rowbytes * y;
  png_read_image(png, out->rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

Decoded Decode(const std::string& path, Want want) {
  PngContext ctx;
  ctx.fp = std::fopen(path.c_str(), "rb");
  if (!ctx.fp) Fail(path, ": cannot open (", std::strerror(errno), ")");
  uint8_t sig[8];
  const size_t n = std::fread(sig, 1, 8, ctx.fp);
  if (n < 8 || png_sig_cmp(sig, 0, 8) != 0) {
    std::fclose(ctx.fp);
    if (n == 0) Fail(path, ": not a PNG file (empty file)");
    Fail(path, ": not a PNG file (bad signature)");
  }
  Decoded out;
  const bool ok = DecodeWithLibpng(&ctx, want, &out);
  std::fclose(ctx.fp);
  if (!ok) {
    std::string msg = ctx.message[0] ? ctx.message : "unknown libpng error";
    if (ctx.eof) msg = "truncated PNG (file ends early)";
    Fail(path, ": ", msg);
  }
  return out;
}

// Writes with libpng to an already opened file. Returns false with ctx->message on error.
bool EncodeWithLibpng(PngContext* ctx, int width, int height, int color_type, int bit_depth,
                      png_bytep* rows, const png_color* palette, int palette_size, bool swap16) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, ctx, OnError, OnWarning);
  if (!png) {
    std::snprintf(ctx->message, sizeof(ctx->message), "out of memory creating the PNG writer");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    std::snprintf(ctx->message, sizeof(ctx->message), "out of memory creating the PNG writer");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, ctx->fp);
  // Level 3 is much faster than the default 6 and only slightly larger on rendered images.
  png_set_compression_level(png, 3);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), bit_depth, color_type,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_PLTE(png, info, palette, palette_size);
  png_write_info(png, info);
  if (swap16) png_set_swap(png);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

void Encode(const std::string& path, int width, int height, int color_type, int bit_depth, const uint8_t* data,
            size_t rowbytes, const std::vector<png_color>& palette) {
  GEOSEM_CHECK(width > 0 && height > 0, path, ": cannot write an empty PNG (", width, "x", height, ")");
  bool swap16 = false;
  if (bit_depth == 16) {
    const uint16_t probe = 1;
    uint8_t first = 0;
    std::memcpy(&first, &probe, 1);
    swap16 = first == 1;
  }
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) rows[y] = const_cast<png_bytep>(data + rowbytes * y);
  WriteFileAtomicVia(path, [&](const std::string& tmp) {
    PngContext ctx;
    ctx.fp = std::fopen(tmp.c_str(), "wb");
    if (!ctx.fp) Fail(path, ": cannot write (", std::strerror(errno), ")");
    const bool ok = EncodeWithLibpng(&ctx, width, height, color_type, bit_depth, rows.data(), palette.data(),
                                     static_cast<int>(palette.size()), swap16);
    const bool flushed = std::fflush(ctx.fp) == 0;
    const int err = errno;
    const bool closed = std::fclose(ctx.fp) == 0;
    if (!ok) Fail(path, ": cannot write PNG (", ctx.message, ")");
    if (!flushed || !closed) Fail(path, ": write failed (", std::strerror(err), ")");
  });
}

}  // namespace

PngInfo ReadPngInfo(const std::string& path) { return Decode(path, Want::kHeader).info; }

void ReadPngSize(const std::string& path, int* width, int* height) {
  const PngInfo info = ReadPngInfo(path);
  if (width) *width = info.width;
  if (height) *height = info.height;
}

ImageRgb ReadPngRgb(const std::string& path) {
  Decoded d = Decode(path, Want::kRgb8);
  ImageRgb img(d.info.width, d.info.height);
  static_assert(sizeof(Rgb8) == 3, "Rgb8 must be packed");
  std::memcpy(img.data(), d.pixels.data(), d.pixels.size());
  return img;
}

void WritePngRgb(const std::string& path, const ImageRgb& image) {
  Encode(path, image.width(), image.height(), PNG_COLOR_TYPE_RGB, 8, reinterpret_cast<const uint8_t*>(image.data()),
         static_cast<size_t>(image.width()) * 3, {});
}

ImageGray ReadPngGray8(const std::string& path) {
  Decoded d = Decode(path, Want::kGray8);
  ImageGray img(d.info.width, d.info.height);
  std::memcpy(img.data(), d.pixels.data(), d.pixels.size());
  return img;
}

void WritePngGray8(const std::string& path, const ImageGray& image) {
  Encode(path, image.width(), image.height(), PNG_COLOR_TYPE_GRAY, 8, image.data(),
         static_cast<size_t>(image.width()), {});
}

Image<uint16_t> ReadPngGray16(const std::string& path) {
  Decoded d = Decode(path, Want::kGray16);
  Image<uint16_t> img(d.info.width, d.info.height);
  std::memcpy(img.data(), d.pixels.data(), d.pixels.size());
  return img;
}

void WritePngGray16(const std::string& path, const Image<uint16_t>& image) {
  Encode(path, image.width(), image.height(), PNG_COLOR_TYPE_GRAY, 16,
         reinterpret_cast<const uint8_t*>(image.data()), static_cast<size_t>(image.width()) * 2, {});
}

ImageGray ReadPngIndices(const std::string& path) {
  Decoded d = Decode(path, Want::kIndices);
  ImageGray img(d.info.width, d.info.height);
  std::memcpy(img.data(), d.pixels.data(), d.pixels.size());
  return img;
}

ImageGray ReadPngIndices(const std::string& path, std::vector<Rgb8>* palette) {
  Decoded d = Decode(path, Want::kIndices);
  ImageGray img(d.info.width, d.info.height);
  std::memcpy(img.data(), d.pixels.data(), d.pixels.size());
  if (palette) *palette = d.palette;
  return img;
}

void WritePngPalette(const std::string& path, const ImageGray& indices, const std::vector<Rgb8>& palette) {
  GEOSEM_CHECK(!palette.empty() && palette.size() <= 256, path, ": palette must have 1..256 entries, got ",
               palette.size());
  for (size_t i = 0; i < indices.size(); ++i) {
    if (indices.data()[i] >= palette.size()) {
      const int x = static_cast<int>(i % indices.width()), y = static_cast<int>(i / indices.width());
      Fail(path, ": pixel (", x, ", ", y, ") has index ", int(indices.data()[i]), " but the palette has only ",
           palette.size(), " entries");
    }
  }
  std::vector<png_color> pal(palette.size());
  for (size_t i = 0; i < palette.size(); ++i) pal[i] = png_color{palette[i].r, palette[i].g, palette[i].b};
  Encode(path, indices.width(), indices.height(), PNG_COLOR_TYPE_PALETTE, 8, indices.data(),
         static_cast<size_t>(indices.width()), pal);
}

}  // namespace geosem::io
