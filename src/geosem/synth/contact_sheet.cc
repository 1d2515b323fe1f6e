#include "geosem/synth/contact_sheet.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/parallel.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/render.h"

namespace geosem::synth {
namespace {

// Nearest-neighbour shrink (labels and depth keep exact values).
template <typename T>
Image<T> ShrinkNearest(const Image<T>& in, int factor) {
  Image<T> out(in.width() / factor, in.height() / factor);
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) out(x, y) = in(x * factor + factor / 2, y * factor + factor / 2);
  return out;
}

std::vector<std::string> SequenceDirs(const std::string& path) {
  namespace fs = std::filesystem;
  GEOSEM_CHECK(fs::is_directory(path), path, ": not a folder");
  if (fs::is_directory(fs::path(path) / "vcam_0")) return {path};
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(path))
    if (e.is_directory() && fs::is_directory(e.path() / "vcam_0")) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  GEOSEM_CHECK(!out.empty(), path, ": holds no sequence folder (<env>_<scene>/vcam_0/...)");
  return out;
}

}  // namespace

void ContactSheetOptions::Check() const {
  GEOSEM_CHECK(tile_width >= 16 && tile_width <= 4096, "contact sheet: tile width must be in 16..4096, got ", tile_width);
  GEOSEM_CHECK(!cams.empty(), "contact sheet: no cameras given");
  for (int c : cams) GEOSEM_CHECK(c >= 0 && c <= 99, "contact sheet: camera index must be in 0..99, got ", c);
  GEOSEM_CHECK(frames_per_sequence >= 1, "contact sheet: frames per sequence must be >= 1, got ", frames_per_sequence);
}

ImageRgb ShrinkRgb(const ImageRgb& in, int factor) {
  GEOSEM_CHECK(factor >= 1, "ShrinkRgb: factor must be >= 1, got ", factor);
  if (factor == 1) return in;
  ImageRgb out(in.width() / factor, in.height() / factor);
  const int n = factor * factor;
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) {
      int r = 0, g = 0, b = 0;
      for (int dy = 0; dy < factor; ++dy)
        for (int dx = 0; dx < factor; ++dx) {
          const Rgb8& c = in(x * factor + dx, y * factor + dy);
          r += c.r;
          g += c.g;
          b += c.b;
        }
      out(x, y) = Rgb8{static_cast<uint8_t>((r + n / 2) / n), static_cast<uint8_t>((g + n / 2) / n),
                       static_cast<uint8_t>((b + n / 2) / n)};
    }
  return out;
}

ImageRgb HorizontalConcat(const std::vector<ImageRgb>& images) {
  GEOSEM_CHECK(!images.empty(), "HorizontalConcat: no images");
  int w = 0;
  const int h = images[0].height();
  for (const auto& im : images) {
    GEOSEM_CHECK(im.height() == h, "HorizontalConcat: heights differ (", im.height(), " vs ", h, ")");
    w += im.width();
  }
  ImageRgb out(w, h);
  int x0 = 0;
  for (const auto& im : images) {
    for (int y = 0; y < h; ++y) std::copy(im.row(y), im.row(y) + im.width(), out.row(y) + x0);
    x0 += im.width();
  }
  return out;
}

ImageRgb VerticalConcat(const std::vector<ImageRgb>& images) {
  GEOSEM_CHECK(!images.empty(), "VerticalConcat: no images");
  int w = 0, h = 0;
  for (const auto& im : images) {
    w = std::max(w, im.width());
    h += im.height();
  }
  ImageRgb out(w, h);
  int y0 = 0;
  for (const auto& im : images) {
    for (int y = 0; y < im.height(); ++y) std::copy(im.row(y), im.row(y) + im.width(), out.row(y0 + y));
    y0 += im.height();
  }
  return out;
}

ImageRgb MakeContactSheet(const std::vector<std::string>& paths, const ContactSheetOptions& options) {
  options.Check();
  GEOSEM_CHECK(!paths.empty(), "contact sheet: no sequence or dataset folder given");
  std::vector<ImageRgb> rows;
  for (const auto& path : paths)
    for (const auto& dir : SequenceDirs(path)) {
      const io::Sequence seq = io::Sequence::Open(dir);
      const std::vector<int> frames = seq.frames();
      GEOSEM_CHECK(!frames.empty(), dir, ": no frames");
      const int nf = std::min<int>(options.frames_per_sequence, static_cast<int>(frames.size()));
      for (int k = 0; k < nf; ++k) {
        const int frame = frames[nf == 1 ? 0 : k * (frames.size() - 1) / (nf - 1)];
        std::vector<ImageRgb> tiles;
        for (int cam : options.cams) {
          const View v = seq.LoadView(cam, frame);
          const int factor = std::max(1, v.rgb.width() / options.tile_width);
          tiles.push_back(ShrinkRgb(v.rgb, factor));
          const ImageRgb labels = v.labels.empty() ? ImageRgb(v.rgb.width(), v.rgb.height()) : ColorizeLabels(v.labels);
          tiles.push_back(ShrinkNearest(labels, factor));
          const ImageRgb depth = v.depth.empty() ? ImageRgb(v.rgb.width(), v.rgb.height()) : ColorizeDepth(v.depth);
          tiles.push_back(ShrinkNearest(depth, factor));
        }
        rows.push_back(HorizontalConcat(tiles));
      }
    }
  return VerticalConcat(rows);
}

void WriteContactSheet(const std::vector<std::string>& paths, const std::string& png_path,
                       const ContactSheetOptions& options) {
  io::WritePngRgb(png_path, MakeContactSheet(paths, options));
}

ImageRgb RenderGardenOverview(int scene, const std::string& env_name, int width, int height, int threads) {
  ImageRgb out;
  auto work = [&] {
    const Garden garden = BuildGarden(scene);
    const GardenRenderer renderer(garden, threads);
    const Environment env = MakeEnvironment(env_name, scene);
    const PinholeCamera camera = PinholeCamera::FromHorizontalFov(60.0 * M_PI / 180, width, height);
    const Eigen::Vector3d centre(garden.size_m / 2, garden.size_m / 2, 0.0);
    const Eigen::Vector3d eye(-3.0, -5.0, 12.5);
    const Rigid3d cam_from_world = LookAt(eye, centre + Eigen::Vector3d(0.6, 0.6, 0), Eigen::Vector3d::UnitZ());
    RenderOptions ro;
    ro.sensor_noise = false;
    const RenderedView v = renderer.Render(camera, cam_from_world, env, 0, ro);
    out = HorizontalConcat({v.rgb, ColorizeLabels(v.labels)});
  };
  RunWithThreadLimit(threads, work);
  return out;
}

}  // namespace geosem::synth
