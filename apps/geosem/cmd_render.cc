// geosem render --mesh M.ply [--gt model.ply] --out top.png: a picture of a labelled mesh from
// above, coloured by class and shaded by height, beside the GT cloud seen from the same camera.
//
// The camera looks straight down (-z, the 3DRMS up axis is +z) from far above the centre of the
// GT cloud's bounding box (or the mesh's), so the view is close to orthographic; north (+y) is
// up in the image. Mesh: Embree ray casting (eval/mesh_scene.h); GT: each point splatted into its
// pixel with a z-buffer (the highest point wins).
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "geosem/io/run_folder.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/eval/class_colors.h"
#include "geosem/eval/mesh_scene.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"

namespace {

using namespace geosem;

struct RenderArgs {
  std::string mesh, gt, out;
  int size = 640;         // width of each panel in pixels
  double margin = 0.05;   // fraction of the extent added around the box
  bool quiet = false;
};

Rgb8 Shade(Rgb8 c, float s) {
  auto f = [s](uint8_t v) { return static_cast<uint8_t>(std::clamp(v * s, 0.0f, 255.0f)); };
  return {f(c.r), f(c.g), f(c.b)};
}

int RunRender(const RenderArgs& a) {
  GEOSEM_CHECK(FileExists(a.mesh), a.mesh, ": mesh file does not exist (--mesh)");
  GEOSEM_CHECK(a.gt.empty() || FileExists(a.gt), a.gt, ": GT cloud does not exist (--gt)");
  GEOSEM_CHECK(a.size >= 16 && a.size <= 8192, "--size must be in 16..8192 pixels, got ", a.size);
  GEOSEM_CHECK(!a.out.empty(), "--out is required");
  {
    OutputGuard guard;
    guard.InputFile(a.mesh, "--mesh");
    if (!a.gt.empty()) guard.InputFile(a.gt, "--gt");
    guard.OutputFile(a.out, "--out");
    guard.Check();
    io::CheckAnnexable(a.out);
  }
  TriangleMesh mesh = io::ReadPlyMesh(a.mesh);
  GEOSEM_CHECK(mesh.num_faces() > 0, a.mesh, ": the mesh has no faces");
  if (mesh.vertex_labels.empty() && mesh.face_labels.empty()) eval::LabelsFromClassColors(&mesh, a.mesh);
  PointCloud gt;
  if (!a.gt.empty()) gt = io::ReadPlyPointCloud(a.gt);
  // The box to show: the GT's when given (the same framing for every run), else the mesh's.
  const std::vector<Eigen::Vector3f>& pts = gt.size() ? gt.points : mesh.vertices;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity()), hi = -lo;
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const float ext = std::max(hi.x() - lo.x(), hi.y() - lo.y()) * static_cast<float>(1 + 2 * a.margin);
  GEOSEM_CHECK(ext > 0 && std::isfinite(ext), a.mesh, ": the scene has no horizontal extent");
  const Eigen::Vector3d c((lo.x() + hi.x()) / 2, (lo.y() + hi.y()) / 2, hi.z());
  const double height = 20.0 * ext;  // far above: nearly orthographic
  const int W = a.size, H = a.size;
  const double f = W * height / ext;
  const PinholeCamera cam(f, f, W / 2.0, H / 2.0, W, H);
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // camera x = east, y = south, z = down
  const Eigen::Vector3d centre = c + Eigen::Vector3d(0, 0, height);
  const Rigid3d cam_from_world = Rigid3d::FromMatrix(R, -R * centre, "render camera");
  const float zlo = lo.z(), zspan = std::max(1e-3f, hi.z() - lo.z());
  auto shade_for = [&](double world_z) {
    return 0.55f + 0.45f * std::clamp(static_cast<float>((world_z - zlo) / zspan), 0.0f, 1.0f);
  };
  const Rgb8 bg{24, 24, 24};
  // Mesh.
  eval::MeshScene scene(mesh, a.mesh);
  eval::RenderOptions ro;
  ro.miss_label = ClassTable::kUnknown;
  const eval::RenderedView v = scene.Render(cam, cam_from_world, ro);
  ImageRgb left(W, H, bg);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (v.face_index(x, y) < 0) continue;
      const double wz = centre.z() - v.depth(x, y);
      left(x, y) = Shade(ClassTable::Color(v.labels(x, y)), shade_for(wz));
    }
  ImageRgb out = left;
  if (gt.size()) {
    ImageRgb right(W, H, bg);
    std::vector<float> zbuf(static_cast<size_t>(W) * H, -std::numeric_limits<float>::infinity());
    for (size_t i = 0; i < gt.size(); ++i) {
      const Eigen::Vector3d pc = cam_from_world * gt.points[i].cast<double>();
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.Project(pc);
      const int x = static_cast<int>(std::floor(uv.x())), y = static_cast<int>(std::floor(uv.y()));
      if (x < 0 || y < 0 || x >= W || y >= H) continue;
      const size_t k = static_cast<size_t>(y) * W + x;
      if (gt.points[i].z() <= zbuf[k]) continue;
      zbuf[k] = gt.points[i].z();
      const uint8_t id = gt.labels.empty() ? ClassTable::kUnknown : ClassTable::ToChallengeId(gt.labels[i]);
      right(x, y) = Shade(ClassTable::Color(id), shade_for(gt.points[i].z()));
    }
    // Side by side with a 4-pixel gap.
    out = ImageRgb(2 * W + 4, H, Rgb8{255, 255, 255});
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        out(x, y) = left(x, y);
        out(W + 4 + x, y) = right(x, y);
      }
  }
  io::WritePngRgb(a.out, out);
  io::AnnexIfInsideRunFolder(a.out);  // e.g. a top view saved into the run folder it shows
  if (!a.quiet)
    std::printf("rendered %s%s%s from above (%.1f m across) -> %s\n", a.mesh.c_str(), gt.size() ? " beside " : "",
                a.gt.c_str(), ext, a.out.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"render", "Picture of a labelled mesh from above, coloured by class, beside the GT cloud",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<RenderArgs>();
       app.add_option("--mesh", a->mesh, "Labelled mesh PLY (vertex label or class colours)")->required();
       app.add_option("--gt", a->gt, "GT point cloud PLY (labels in scalar_s), shown on the right");
       app.add_option("--out", a->out, "Output PNG")->required();
       app.add_option("--size", a->size, "Panel width and height in pixels")->capture_default_str();
       app.add_flag("--quiet", a->quiet, "No summary line");
       return [a] { return RunRender(*a); };
     }});

}  // namespace
