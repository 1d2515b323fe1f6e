// PNG reader/writer tests. OpenCV's decoder/encoder is the independent reference.
#include "geosem/io/png.h"

#include <gtest/gtest.h>

#include <png.h>

#include <zlib.h>

#include <csetjmp>
#include <cstring>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "geosem/core/class_table.h"
#include "geosem/io/test_util.h"

namespace geosem::io {
namespace {
using testing::ExpectErrorNaming;
using testing::SharedData;
using testing::TempDir;

ImageRgb RandomRgb(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  ImageRgb img(w, h);
  for (auto& p : img.vec()) p = Rgb8{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())};
  return img;
}

TEST(Png, RgbRoundTripAndOpenCvAgrees) {
  TempDir dir("png_rgb");
  const ImageRgb img = RandomRgb(37, 23, 1);
  const std::string path = dir / "a.png";
  WritePngRgb(path, img);
  EXPECT_EQ(ReadPngRgb(path), img);
  int w = 0, h = 0;
  ReadPngSize(path, &w, &h);
  EXPECT_EQ(w, 37);
  EXPECT_EQ(h, 23);
  // Independent decoder: OpenCV returns BGR.
  const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(m.type(), CV_8UC3);
  ASSERT_EQ(m.cols, 37);
  ASSERT_EQ(m.rows, 23);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Vec3b v = m.at<cv::Vec3b>(y, x);
      ASSERT_EQ(v[2], img(x, y).r);
      ASSERT_EQ(v[1], img(x, y).g);
      ASSERT_EQ(v[0], img(x, y).b);
    }
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"a.png"});  // no temporary left behind
}

TEST(Png, ReadsOpenCvWrittenRgbaGray16AndGrayAsRgb) {
  TempDir dir("png_cv");
  std::mt19937 rng(2);
  cv::Mat rgba(9, 11, CV_8UC4), gray16(9, 11, CV_16UC1), gray(9, 11, CV_8UC1);
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 11; ++x) {
      rgba.at<cv::Vec4b>(y, x) = cv::Vec4b(uint8_t(rng()), uint8_t(rng()), uint8_t(rng()), uint8_t(rng()));
      gray16.at<uint16_t>(y, x) = uint16_t(rng());
      gray.at<uint8_t>(y, x) = uint8_t(rng());
    }
  ASSERT_TRUE(cv::imwrite(dir / "rgba.png", rgba));
  ASSERT_TRUE(cv::imwrite(dir / "g16.png", gray16));
  ASSERT_TRUE(cv::imwrite(dir / "g8.png", gray));
  const ImageRgb a = ReadPngRgb(dir / "rgba.png");
  const Image<uint16_t> g16 = ReadPngGray16(dir / "g16.png");
  const ImageRgb g16rgb = ReadPngRgb(dir / "g16.png");
  const ImageGray g8 = ReadPngGray8(dir / "g8.png");
  const ImageRgb g8rgb = ReadPngRgb(dir / "g8.png");
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 11; ++x) {
      const cv::Vec4b v = rgba.at<cv::Vec4b>(y, x);
      ASSERT_EQ(a(x, y), (Rgb8{v[2], v[1], v[0]}));  // alpha dropped
      ASSERT_EQ(g16(x, y), gray16.at<uint16_t>(y, x));
      // 16 -> 8 bit scaling: the nearest 8-bit value of v / 257.
      const int expect8 = static_cast<int>(std::lround(gray16.at<uint16_t>(y, x) / 257.0));
      ASSERT_NEAR(g16rgb(x, y).r, expect8, 1);
      ASSERT_EQ(g16rgb(x, y).r, g16rgb(x, y).g);
      ASSERT_EQ(g8(x, y), gray.at<uint8_t>(y, x));
      ASSERT_EQ(g8rgb(x, y), (Rgb8{g8(x, y), g8(x, y), g8(x, y)}));
    }
}

TEST(Png, Gray8AndGray16RoundTripAndOpenCvAgrees) {
  TempDir dir("png_gray");
  std::mt19937 rng(3);
  ImageGray g8(31, 17);
  Image<uint16_t> g16(31, 17);
  for (auto& v : g8.vec()) v = uint8_t(rng());
  for (auto& v : g16.vec()) v = uint16_t(rng());
  g16(0, 0) = 0x1234;  // byte order is visible in this value
  WritePngGray8(dir / "g8.png", g8);
  WritePngGray16(dir / "g16.png", g16);
  EXPECT_EQ(ReadPngGray8(dir / "g8.png"), g8);
  EXPECT_EQ(ReadPngGray16(dir / "g16.png"), g16);
  const cv::Mat m16 = cv::imread(dir / "g16.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(m16.type(), CV_16UC1);
  EXPECT_EQ(m16.at<uint16_t>(0, 0), 0x1234);
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 31; ++x) ASSERT_EQ(m16.at<uint16_t>(y, x), g16(x, y));
  const PngInfo info = ReadPngInfo(dir / "g16.png");
  EXPECT_EQ(info.bit_depth, 16);
  EXPECT_EQ(info.channels, 1);
  EXPECT_FALSE(info.palette);
  // Type mismatches are errors naming the file.
  ExpectErrorNaming([&] { ReadPngGray16(dir / "g8.png"); }, dir / "g8.png", "16-bit");
  ExpectErrorNaming([&] { ReadPngGray8(dir / "g16.png"); }, dir / "g16.png", "8-bit");
}

TEST(Png, PaletteRoundTripWritesRealPlteChunk) {
  TempDir dir("png_pal");
  const std::vector<Rgb8> palette = {{10, 20, 30}, {200, 0, 5}, {0, 255, 0}, {7, 7, 7}, {1, 2, 3}};
  ImageGray idx(13, 7);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 13; ++x) idx(x, y) = uint8_t((x * 3 + y) % palette.size());
  const std::string path = dir / "p.png";
  WritePngPalette(path, idx, palette);
  std::vector<Rgb8> pal;
  EXPECT_EQ(ReadPngIndices(path, &pal), idx);
  EXPECT_EQ(ReadPngIndices(path), idx);
  EXPECT_EQ(pal, palette);
  const PngInfo info = ReadPngInfo(path);
  EXPECT_TRUE(info.palette);
  EXPECT_EQ(info.palette_size, 5);
  // Raw file: a PLTE chunk of 5 * 3 bytes holding the colours.
  const auto bytes = testing::Bytes(path);
  const std::string s(bytes.begin(), bytes.end());
  const size_t plte = s.find("PLTE");
  ASSERT_NE(plte, std::string::npos);
  const uint32_t len = (uint32_t(bytes[plte - 4]) << 24) | (uint32_t(bytes[plte - 3]) << 16) |
                       (uint32_t(bytes[plte - 2]) << 8) | bytes[plte - 1];
  EXPECT_EQ(len, 15u);
  EXPECT_EQ(bytes[plte + 4 + 3], 200);  // palette[1].r
  // Independent decoder: OpenCV expands indices to palette colours.
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(m.type(), CV_8UC3);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 13; ++x) {
      const Rgb8 c = palette[idx(x, y)];
      const cv::Vec3b v = m.at<cv::Vec3b>(y, x);
      ASSERT_EQ(v, cv::Vec3b(c.b, c.g, c.r));
    }
  // Our RGB reader expands it the same way.
  const ImageRgb rgb = ReadPngRgb(path);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 13; ++x) ASSERT_EQ(rgb(x, y), palette[idx(x, y)]);
}

TEST(Png, IndicesAcceptGray8AndLowBitPalettesRejectRgb) {
  TempDir dir("png_idx");
  ImageGray g(5, 4);
  for (size_t i = 0; i < g.size(); ++i) g.data()[i] = uint8_t(i * 11);
  WritePngGray8(dir / "g.png", g);
  EXPECT_EQ(ReadPngIndices(dir / "g.png"), g);
  WritePngRgb(dir / "rgb.png", RandomRgb(5, 4, 4));
  ExpectErrorNaming([&] { ReadPngIndices(dir / "rgb.png"); }, dir / "rgb.png", "palette");
  WritePngPalette(dir / "p.png", ImageGray(5, 4, 2), {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}});
  EXPECT_EQ(ReadPngIndices(dir / "p.png"), ImageGray(5, 4, 2));
}

// Writes a PNG straight through libpng with any bit depth and interlacing (test-only encoder).
bool WriteRawPng(const std::string& path, const ImageGray& values, int color_type, int bit_depth, bool interlace,
                 const std::vector<png_color>& palette, const std::vector<png_byte>& trns = {}) {
  FILE* fp = std::fopen(path.c_str(), "wb");
  if (!fp) return false;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  std::vector<png_bytep> rows(values.height());
  for (int y = 0; y < values.height(); ++y) rows[y] = const_cast<png_bytep>(values.row(y));
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(fp);
    return false;
  }
  png_init_io(png, fp);
  png_set_IHDR(png, info, values.width(), values.height(), bit_depth, color_type,
               interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (!palette.empty()) png_set_PLTE(png, info, palette.data(), static_cast<int>(palette.size()));
  if (!trns.empty()) png_set_tRNS(png, info, trns.data(), static_cast<int>(trns.size()), nullptr);
  png_write_info(png, info);
  if (bit_depth < 8) png_set_packing(png);  // rows hold one value per byte
  png_set_interlace_handling(png);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(fp);
  return true;
}

TEST(Png, LowBitDepthAndInterlacedFiles) {
  TempDir dir("png_lowbit");
  ImageGray v(19, 11);
  for (int y = 0; y < 11; ++y)
    for (int x = 0; x < 19; ++x) v(x, y) = uint8_t((x + 2 * y) % 4);
  const std::vector<png_color> pal = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {9, 8, 7}};
  for (bool interlace : {false, true}) {
    const std::string p = dir / (interlace ? "p2i.png" : "p2.png");
    ASSERT_TRUE(WriteRawPng(p, v, PNG_COLOR_TYPE_PALETTE, 2, interlace, pal));
    EXPECT_EQ(ReadPngInfo(p).bit_depth, 2);
    EXPECT_EQ(ReadPngIndices(p), v) << p;
    const ImageRgb rgb = ReadPngRgb(p);
    for (int y = 0; y < 11; ++y)
      for (int x = 0; x < 19; ++x) {
        const png_color c = pal[v(x, y)];
        ASSERT_EQ(rgb(x, y), (Rgb8{c.red, c.green, c.blue}));
      }
    // With a tRNS chunk (transparent entries) the colours are the same and the alpha dropped.
    const std::string pt = dir / (interlace ? "p2ti.png" : "p2t.png");
    ASSERT_TRUE(WriteRawPng(pt, v, PNG_COLOR_TYPE_PALETTE, 2, interlace, pal, {0, 128}));
    EXPECT_TRUE(ReadPngInfo(pt).alpha);
    EXPECT_EQ(ReadPngRgb(pt), rgb);
    EXPECT_EQ(ReadPngIndices(pt), v);
    // 2-bit gray: values 0..3 expand to 0, 85, 170, 255.
    const std::string g = dir / (interlace ? "g2i.png" : "g2.png");
    ASSERT_TRUE(WriteRawPng(g, v, PNG_COLOR_TYPE_GRAY, 2, interlace, {}));
    const ImageGray g8 = ReadPngGray8(g);
    for (int y = 0; y < 11; ++y)
      for (int x = 0; x < 19; ++x) ASSERT_EQ(g8(x, y), v(x, y) * 85);
    // An 8-bit gray interlaced file of ids reads as indices.
    const std::string gi = dir / (interlace ? "g8i.png" : "g8.png");
    ASSERT_TRUE(WriteRawPng(gi, v, PNG_COLOR_TYPE_GRAY, 8, interlace, {}));
    EXPECT_EQ(ReadPngIndices(gi), v);
  }
}

TEST(Png, WriteRejectsIndexOutsidePaletteAndLeavesOldFile) {
  TempDir dir("png_fail");
  const std::string path = dir / "p.png";
  WritePngPalette(path, ImageGray(4, 4, 1), {{0, 0, 0}, {9, 9, 9}});
  const auto before = testing::Bytes(path);
  ImageGray bad(4, 4, 0);
  bad(3, 2) = 5;
  ExpectErrorNaming([&] { WritePngPalette(path, bad, {{0, 0, 0}, {9, 9, 9}}); }, path, "(3, 2)");
  EXPECT_EQ(testing::Bytes(path), before);
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"p.png"});
  // A folder that does not exist: an error naming the file, and nothing is created.
  const std::string missing = dir / "no/such/dir/x.png";
  ExpectErrorNaming([&] { WritePngRgb(missing, RandomRgb(3, 3, 5)); }, missing, "cannot write");
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"p.png"});
}

TEST(Png, BadInputNamesTheFile) {
  TempDir dir("png_bad");
  const std::string missing = dir / "missing.png";
  ExpectErrorNaming([&] { ReadPngRgb(missing); }, missing, "cannot open");
  ExpectErrorNaming([&] { ReadPngSize(missing, nullptr, nullptr); }, missing);

  const std::string text = dir / "text.png";
  testing::WriteText(text, "this is not a png file at all");
  ExpectErrorNaming([&] { ReadPngRgb(text); }, text, "not a PNG");
  ExpectErrorNaming([&] { ReadPngSize(text, nullptr, nullptr); }, text, "not a PNG");

  const std::string empty = dir / "empty.png";
  testing::WriteText(empty, "");
  ExpectErrorNaming([&] { ReadPngIndices(empty); }, empty, "not a PNG");

  // Truncated at several points: in the header, in IDAT, before IEND.
  const std::string full = dir / "full.png";
  WritePngRgb(full, RandomRgb(64, 48, 6));
  const size_t n = testing::Bytes(full).size();
  for (size_t keep : {size_t(12), size_t(40), n / 2, n - 13}) {
    const std::string cut = dir / ("cut" + std::to_string(keep) + ".png");
    testing::WriteBytes(cut, testing::Bytes(full));
    testing::Truncate(cut, keep);
    ExpectErrorNaming([&] { ReadPngRgb(cut); }, cut);
  }
  const std::string cut = dir / "cut_half.png";
  testing::WriteBytes(cut, testing::Bytes(full));
  testing::Truncate(cut, n / 2);
  ExpectErrorNaming([&] { ReadPngRgb(cut); }, cut, "truncated");

  // A valid header (correct CRC) claiming 60000 x 60000 pixels: refused before allocating.
  {
    auto big = testing::Bytes(full);
    // IHDR data starts at byte 16: width, height (big-endian), then the CRC over type + data.
    const uint8_t dims[8] = {0, 0, 0xea, 0x60, 0, 0, 0xea, 0x60};
    std::memcpy(&big[16], dims, 8);
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), &big[12], 4 + 13);
    big[29] = uint8_t(crc >> 24), big[30] = uint8_t(crc >> 16), big[31] = uint8_t(crc >> 8), big[32] = uint8_t(crc);
    const std::string huge = dir / "huge.png";
    testing::WriteBytes(huge, big);
    // The header alone is refused too (every reader, ReadPngSize included: issue 24, a 746 KB
    // all-zero 16000x16000 PNG made stereo run for minutes): one line naming the size and limit.
    int w = 0, h = 0;
    ExpectErrorNaming([&] { ReadPngSize(huge, &w, &h); }, huge, "image is 60000x60000 (3600 megapixels), above geosem's limit of 67 megapixels");
    ExpectErrorNaming([&] { ReadPngRgb(huge); }, huge, "refused before decoding");
    // At the limit: 8192 x 8192 is a size, not an error (the header reads).
    const uint8_t at_limit[8] = {0, 0, 0x20, 0, 0, 0, 0x20, 0};
    std::memcpy(&big[16], at_limit, 8);
    const uLong crc2 = crc32(crc32(0L, Z_NULL, 0), &big[12], 4 + 13);
    big[29] = uint8_t(crc2 >> 24), big[30] = uint8_t(crc2 >> 16), big[31] = uint8_t(crc2 >> 8), big[32] = uint8_t(crc2);
    testing::WriteBytes(huge, big);
    ReadPngSize(huge, &w, &h);
    EXPECT_EQ(w, 8192);
  }
  // Corrupted pixel data (CRC mismatch in IDAT).
  auto bytes = testing::Bytes(full);
  bytes[n / 2] ^= 0x5a;
  const std::string corrupt = dir / "corrupt.png";
  testing::WriteBytes(corrupt, bytes);
  ExpectErrorNaming([&] { ReadPngRgb(corrupt); }, corrupt);
}

// The real 3DRMS 2017 label image: a palette PNG whose indices are class ids.
TEST(PngRealData, Rdms2017LabelIdsAndPalette) {
  const std::string path = SharedData("3drms/real-2017-sample/uvc_camera_cam_0_f00140_gtr.png");
  std::vector<Rgb8> pal;
  const ImageGray ids = ReadPngIndices(path, &pal);
  EXPECT_EQ(ids.width(), 752);
  EXPECT_EQ(ids.height(), 480);
  std::set<int> present(ids.vec().begin(), ids.vec().end());
  EXPECT_EQ(present, (std::set<int>{0, 1, 2, 3, 4, 5, 7, 8, 9, 11}));
  EXPECT_EQ(ClassTable::ToChallengeId(11), ClassTable::kBackground);
  // What the file's palette holds: 10 entries, exactly the ClassTable colours of ids 0..9
  // (id 11 is used by pixels but has no PLTE entry).
  const PngInfo info = ReadPngInfo(path);
  EXPECT_TRUE(info.palette);
  EXPECT_EQ(info.bit_depth, 8);
  EXPECT_EQ(pal.size(), 10u);
  for (uint8_t id = 0; id < std::min<size_t>(pal.size(), ClassTable::kNumIds); ++id)
    EXPECT_EQ(pal[id], ClassTable::Color(id)) << "palette entry " << int(id);
  // Independent decoder: OpenCV's colours equal palette[index] wherever the index has an entry.
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(m.cols, 752);
  size_t checked = 0;
  for (int y = 0; y < ids.height(); ++y)
    for (int x = 0; x < ids.width(); ++x) {
      if (ids(x, y) >= pal.size()) continue;
      const Rgb8 c = pal[ids(x, y)];
      ASSERT_EQ(m.at<cv::Vec3b>(y, x), cv::Vec3b(c.b, c.g, c.r)) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, ids.size() * 9 / 10);
  // The matching RGB image has the same size.
  int w = 0, h = 0;
  ReadPngSize(SharedData("3drms/real-2017-sample/uvc_camera_cam_0_f00140_undist.png"), &w, &h);
  EXPECT_EQ(w, 752);
  EXPECT_EQ(h, 480);
}

TEST(PngRealData, KittiDisparity16BitMatchesOpenCv) {
  const std::string path = SharedData("stereo/kitti2015-000046/disp_occ_0/000046_10.png");
  const Image<uint16_t> d = ReadPngGray16(path);
  EXPECT_EQ(d.width(), 1242);
  EXPECT_EQ(d.height(), 375);
  const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(m.type(), CV_16UC1);
  size_t valid = 0;
  uint16_t max_v = 0;
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) {
      ASSERT_EQ(d(x, y), m.at<uint16_t>(y, x));
      valid += d(x, y) != 0;
      max_v = std::max(max_v, d(x, y));
    }
  // KITTI: disparity = value / 256; sparse LiDAR GT, disparities well under 256 px.
  EXPECT_GT(valid, d.size() / 10);
  EXPECT_LT(valid, d.size());
  EXPECT_GT(max_v / 256.0, 10.0);
  EXPECT_LT(max_v / 256.0, 256.0);
}

TEST(PngRealData, SevenScenesDepthIsGray16) {
  const std::string path = SharedData("rgbd/7scenes-frames-150-199/frame-000150.depth.png");
  const Image<uint16_t> d = ReadPngGray16(path);
  EXPECT_EQ(d.width(), 640);
  EXPECT_EQ(d.height(), 480);
  const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  for (int y = 0; y < 480; y += 7)
    for (int x = 0; x < 640; x += 5) ASSERT_EQ(d(x, y), m.at<uint16_t>(y, x));
}

}  // namespace
}  // namespace geosem::io
