#include "geosem/report/images.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/mesh_metrics.h"

namespace geosem::report {

ImageRgb RenderTopDown(const TriangleMesh& mesh, const std::vector<Rgb8>& colors, int width) {
  GEOSEM_CHECK(width >= 8, "RenderTopDown: width must be >= 8, got ", width);
  GEOSEM_CHECK(colors.empty() || colors.size() == mesh.vertices.size(), "RenderTopDown: ", colors.size(),
               " colours for ", mesh.vertices.size(), " vertices");
  if (mesh.vertices.empty()) return ImageRgb(width, width / 2, Rgb8{255, 255, 255});
  Eigen::Vector3f lo = mesh.vertices[0], hi = mesh.vertices[0];
  for (const auto& p : mesh.vertices) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const float ex = std::max(hi.x() - lo.x(), 1e-6f), ey = std::max(hi.y() - lo.y(), 1e-6f);
  const int margin = 4;
  const float scale = (width - 2 * margin) / ex;
  const int height = std::clamp(static_cast<int>(std::ceil(ey * scale)) + 2 * margin, 8, 2 * width);
  const float s = std::min(scale, (height - 2 * margin) / ey);
  ImageRgb img(width, height, Rgb8{255, 255, 255});
  std::vector<float> zbuf(static_cast<size_t>(width) * height, -std::numeric_limits<float>::infinity());
  auto color_of = [&](int v) -> Eigen::Vector3f {
    Rgb8 c = !colors.empty() ? colors[v]
             : !mesh.vertex_labels.empty() ? ClassTable::Color(mesh.vertex_labels[v])
             : !mesh.vertex_colors.empty() ? mesh.vertex_colors[v] : Rgb8{180, 180, 180};
    return Eigen::Vector3f(c.r, c.g, c.b);
  };
  const Eigen::Vector3f light = Eigen::Vector3f(0.3f, 0.4f, 1.0f).normalized();
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3f& a = mesh.vertices[f[0]];
    const Eigen::Vector3f& b = mesh.vertices[f[1]];
    const Eigen::Vector3f& c = mesh.vertices[f[2]];
    Eigen::Vector3f n = (b - a).cross(c - a);
    if (n.norm() < 1e-20f) continue;
    n.normalize();
    const float shade = 0.35f + 0.65f * std::abs(n.dot(light));
    // Image coordinates: x right, y down = -world y.
    const float px[3] = {margin + (a.x() - lo.x()) * s, margin + (b.x() - lo.x()) * s, margin + (c.x() - lo.x()) * s};
    const float py[3] = {margin + (hi.y() - a.y()) * s, margin + (hi.y() - b.y()) * s, margin + (hi.y() - c.y()) * s};
    const float pz[3] = {a.z(), b.z(), c.z()};
    const Eigen::Vector3f col[3] = {color_of(f[0]), color_of(f[1]), color_of(f[2])};
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({px[0], px[1], px[2]}))));
    const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max({px[0], px[1], px[2]}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({py[0], py[1], py[2]}))));
    const int y1 = std::min(height - 1, static_cast<int>(std::ceil(std::max({py[0], py[1], py[2]}))));
    const float area = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
    if (std::abs(area) < 1e-12f) continue;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const float qx = x + 0.5f, qy = y + 0.5f;
        const float w0 = ((px[1] - qx) * (py[2] - qy) - (px[2] - qx) * (py[1] - qy)) / area;
        const float w1 = ((px[2] - qx) * (py[0] - qy) - (px[0] - qx) * (py[2] - qy)) / area;
        const float w2 = 1.f - w0 - w1;
        if (w0 < -1e-4f || w1 < -1e-4f || w2 < -1e-4f) continue;
        const float z = w0 * pz[0] + w1 * pz[1] + w2 * pz[2];
        float& zb = zbuf[static_cast<size_t>(y) * width + x];
        if (z <= zb) continue;
        zb = z;
        const Eigen::Vector3f rgb = (w0 * col[0] + w1 * col[1] + w2 * col[2]) * shade;
        img(x, y) = Rgb8{static_cast<uint8_t>(std::clamp(rgb.x(), 0.f, 255.f)),
                         static_cast<uint8_t>(std::clamp(rgb.y(), 0.f, 255.f)),
                         static_cast<uint8_t>(std::clamp(rgb.z(), 0.f, 255.f))};
      }
  }
  return img;
}

ImageRgb DepthErrorImage(const DepthImage& pred, const DepthImage& gt, float max_m) {
  GEOSEM_CHECK(pred.SameSize(gt), "DepthErrorImage: prediction ", pred.width(), "x", pred.height(), " but GT ",
               gt.width(), "x", gt.height());
  ImageRgb out(gt.width(), gt.height());
  for (int y = 0; y < gt.height(); ++y)
    for (int x = 0; x < gt.width(); ++x) {
      const float p = pred(x, y), g = gt(x, y);
      if (p > 0 && g > 0 && std::isfinite(p) && std::isfinite(g)) out(x, y) = eval::ErrorColor(std::abs(p - g), max_m);
    }
  return out;
}

ImageRgb Downscale(const ImageRgb& in, int factor) {
  GEOSEM_CHECK(factor >= 1, "Downscale: factor must be >= 1, got ", factor);
  if (factor == 1) return in;
  ImageRgb out(std::max(1, in.width() / factor), std::max(1, in.height() / factor));
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) out(x, y) = in(x * factor, y * factor);
  return out;
}

}  // namespace geosem::report
