#include "geosem/eval/rdms_protocol.h"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "geosem/core/error.h"
#include "geosem/core/parallel.h"
#include "geosem/core/progress.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/rdms.h"

namespace geosem::eval {

namespace {

uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
// Uniform in [0, 1) with 53 random bits.
double Uniform(uint64_t& state) { return static_cast<double>(SplitMix64(state) >> 11) * 0x1.0p-53; }

uint64_t FaceStream(uint64_t seed, size_t face) {
  uint64_t s = seed ^ (0xD1B54A32D192ED03ull * (static_cast<uint64_t>(face) + 1));
  SplitMix64(s);
  return s;
}

}  // namespace

void RdmsOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(density_per_m2) && density_per_m2 > 0, "RdmsOptions.density_per_m2: expected > 0, got ",
               density_per_m2);
  GEOSEM_CHECK(box.min.allFinite() && box.max.allFinite() && (box.min.array() <= box.max.array()).all(),
               "RdmsOptions.box: expected finite min <= max");
  GEOSEM_CHECK(std::isfinite(grid_m) && grid_m > 0, "RdmsOptions.grid_m: expected > 0, got ", grid_m);
  GEOSEM_CHECK(accuracy_quantile > 0 && accuracy_quantile <= 1,
               "RdmsOptions.accuracy_quantile: expected a value in (0, 1], got ", accuracy_quantile);
  GEOSEM_CHECK(std::isfinite(completeness_threshold_m) && completeness_threshold_m > 0,
               "RdmsOptions.completeness_threshold_m: expected > 0, got ", completeness_threshold_m);
  GEOSEM_CHECK(threads >= 0, "RdmsOptions.threads: expected >= 0 (0 = all cores), got ", threads);
  semantic.Check();
  render.Check();
}

void ViewSelection::Check() const {
  GEOSEM_CHECK(frame_step >= 1, "ViewSelection.frame_step: expected >= 1, got ", frame_step);
  for (int c : cams) GEOSEM_CHECK(c >= 0, "ViewSelection.cams: expected camera indices >= 0, got ", c);
}

std::vector<Eigen::Vector3f> SampleMeshSurface(const TriangleMesh& mesh, double density_per_m2, uint64_t seed,
                                               int threads) {
  GEOSEM_CHECK(std::isfinite(density_per_m2) && density_per_m2 > 0, "SampleMeshSurface: density must be > 0, got ",
               density_per_m2);
  const size_t nf = mesh.faces.size();
  const int64_t nv = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      GEOSEM_CHECK(mesh.faces[f][k] >= 0 && mesh.faces[f][k] < nv, "mesh: face ", f, " has vertex index ",
                   mesh.faces[f][k], " (", nv, " vertices)");
  auto corner = [&](size_t f, int k) { return mesh.vertices[mesh.faces[f][k]].cast<double>(); };
  // Pass 1: per-face counts (the stream's first draw decides the fractional point).
  std::vector<uint64_t> offset(nf + 1, 0);
  ParallelFor(nf, threads, 4096, [&](size_t b, size_t e) {
    for (size_t f = b; f < e; ++f) {
      const Eigen::Vector3d a = corner(f, 0);
      const double area = 0.5 * (corner(f, 1) - a).cross(corner(f, 2) - a).norm();
      const double expect = std::isfinite(area) ? area * density_per_m2 : 0.0;
      uint64_t s = FaceStream(seed, f);
      const double whole = std::floor(expect);
      offset[f + 1] = static_cast<uint64_t>(whole) + (Uniform(s) < expect - whole ? 1 : 0);
    }
  });
  for (size_t f = 0; f < nf; ++f) offset[f + 1] += offset[f];
  std::vector<Eigen::Vector3f> out(offset[nf]);
  // Pass 2: the points (same stream, continued).
  ParallelFor(nf, threads, 4096, [&](size_t b, size_t e) {
    for (size_t f = b; f < e; ++f) {
      uint64_t s = FaceStream(seed, f);
      Uniform(s);
      const Eigen::Vector3d a = corner(f, 0), bb = corner(f, 1), c = corner(f, 2);
      for (uint64_t i = offset[f]; i < offset[f + 1]; ++i) {
        // Uniform on the triangle: sqrt warp of the first coordinate.
        const double r1 = std::sqrt(Uniform(s)), r2 = Uniform(s);
        out[i] = ((1 - r1) * a + r1 * (1 - r2) * bb + r1 * r2 * c).cast<float>();
      }
    }
  });
  return out;
}

std::vector<Eigen::Vector3f> CropToBox(const std::vector<Eigen::Vector3f>& points, const Box3f& box) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(points.size());
  for (const auto& p : points)
    if (box.Contains(p)) out.push_back(p);
  return out;
}

std::vector<size_t> GridSubsampleIndices(const std::vector<Eigen::Vector3f>& points, double cell_m, int threads) {
  GEOSEM_CHECK(std::isfinite(cell_m) && cell_m > 0, "GridSubsample: cell size must be > 0, got ", cell_m);
  if (points.empty()) return {};
  // Integer cell of every point, and the cell range.
  std::vector<Eigen::Matrix<int64_t, 3, 1>> cell(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    GEOSEM_CHECK(points[i].allFinite(), "GridSubsample: point ", i, " is not finite");
    const Eigen::Vector3d k = (points[i].cast<double>() / cell_m).array().floor();
    GEOSEM_CHECK((k.array().abs() < 4e18).all(), "GridSubsample: point ", i, " is too far from the origin for cell ",
                 cell_m);
    cell[i] = k.cast<int64_t>();
  }
  Eigen::Matrix<int64_t, 3, 1> lo = cell[0], hi = cell[0];
  for (const auto& c : cell) lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
  const Eigen::Matrix<int64_t, 3, 1> span = hi - lo;
  auto better = [&](size_t a, size_t b) {  // a nearer its cell centre than b (same cell), ties: lower index
    const Eigen::Vector3d ca = (cell[a].cast<double>().array() + 0.5) * cell_m;
    const double da = (points[a].cast<double>() - ca).squaredNorm();
    const double db = (points[b].cast<double>() - ca).squaredNorm();
    return da < db || (da == db && a < b);
  };
  std::vector<size_t> keep;
  if ((span.array() < (int64_t{1} << 21)).all()) {
    // Cells fit a 63-bit key: sort (key, index) pairs, then pick the best point of each run.
    std::vector<std::pair<uint64_t, size_t>> e(points.size());
    ParallelFor(points.size(), threads, 8192, [&](size_t b, size_t end) {
      for (size_t i = b; i < end; ++i) {
        const Eigen::Matrix<int64_t, 3, 1> k = cell[i] - lo;
        e[i] = {(static_cast<uint64_t>(k.x()) << 42) | (static_cast<uint64_t>(k.y()) << 21) | static_cast<uint64_t>(k.z()),
                i};
      }
    });
    if (threads == 1)
      std::sort(e.begin(), e.end());
    else
      tbb::parallel_sort(e.begin(), e.end());  // pairs are distinct: a total order, deterministic
    for (size_t i = 0; i < e.size();) {
      size_t j = i, best = e[i].second;
      while (j < e.size() && e[j].first == e[i].first) {
        if (better(e[j].second, best)) best = e[j].second;
        ++j;
      }
      keep.push_back(best);
      i = j;
    }
  } else {
    // Huge extent: sort indices by the full cell triple.
    std::vector<size_t> order(points.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto less = [&](size_t a, size_t b) {
      const auto& ca = cell[a];
      const auto& cb = cell[b];
      if (ca.x() != cb.x()) return ca.x() < cb.x();
      if (ca.y() != cb.y()) return ca.y() < cb.y();
      if (ca.z() != cb.z()) return ca.z() < cb.z();
      return a < b;
    };
    std::sort(order.begin(), order.end(), less);
    for (size_t i = 0; i < order.size();) {
      size_t j = i, best = order[i];
      while (j < order.size() && cell[order[j]] == cell[order[i]]) {
        if (better(order[j], best)) best = order[j];
        ++j;
      }
      keep.push_back(best);
      i = j;
    }
  }
  std::sort(keep.begin(), keep.end());
  return keep;
}

std::vector<Eigen::Vector3f> GridSubsample(const std::vector<Eigen::Vector3f>& points, double cell_m, int threads) {
  const std::vector<size_t> keep = GridSubsampleIndices(points, cell_m, threads);
  std::vector<Eigen::Vector3f> out;
  out.reserve(keep.size());
  for (size_t i : keep) out.push_back(points[i]);
  return out;
}

RdmsGeometry EvaluateRdmsGeometry(const TriangleMesh& mesh, const MeshScene& scene,
                                  const std::vector<Eigen::Vector3f>& gt_points, const RdmsOptions& options) {
  options.Check();
  GEOSEM_CHECK(scene.num_faces() == mesh.faces.size(), "EvaluateRdmsGeometry: the scene was built from another mesh (",
               scene.num_faces(), " vs ", mesh.faces.size(), " faces)");
  RdmsGeometry r;
  const std::vector<Eigen::Vector3f> samples = SampleMeshSurface(mesh, options.density_per_m2, options.seed,
                                                                 options.threads);
  r.mesh_samples = samples.size();
  std::vector<Eigen::Vector3f> rec = CropToBox(samples, options.box);
  r.mesh_samples_in_box = rec.size();
  rec = GridSubsample(rec, options.grid_m, options.threads);
  r.rec_points = rec.size();
  std::vector<Eigen::Vector3f> gt = CropToBox(gt_points, options.box);
  r.gt_points_in_box = gt.size();
  gt = GridSubsample(gt, options.grid_m, options.threads);
  r.gt_points = gt.size();

  const PointIndex gt_index(gt);
  const std::vector<float> acc = gt_index.Distances(rec, options.threads);
  const std::vector<float> comp = scene.Distances(gt, options.threads);
  r.rec_to_gt = ComputeDistanceStats(acc, options.completeness_threshold_m, options.accuracy_quantile);
  r.gt_to_mesh = ComputeDistanceStats(comp, options.completeness_threshold_m, options.accuracy_quantile);
  r.accuracy_m = r.rec_to_gt.quantile;
  r.completeness = r.gt_to_mesh.frac_below;
  return r;
}

size_t AccumulateRenderedLabels(const MeshScene& scene, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                const LabelImage& gt_labels, const RdmsOptions& options, ConfusionMatrix* matrix,
                                const char* where) {
  GEOSEM_CHECK(gt_labels.SameSize(camera.width, camera.height), where, ": label image is ", gt_labels.width(), "x",
               gt_labels.height(), " but the camera is ", camera.width, "x", camera.height);
  RenderOptions ro = options.render;
  ro.threads = options.threads;
  const RenderedView view = scene.Render(camera, cam_from_world, ro);
  matrix->AddImages(gt_labels, view.labels, where);
  size_t covered = 0;
  for (size_t i = 0; i < gt_labels.size(); ++i) {
    uint8_t g = gt_labels.data()[i];
    if (options.semantic.map_to_challenge_ids) g = ClassTable::ToChallengeId(g);
    covered += g != ClassTable::kUnknown && view.face_index.data()[i] >= 0;
  }
  return covered;
}

RdmsSemantic EvaluateRdmsSemantics(const MeshScene& scene, const io::Sequence& sequence,
                                   const ViewSelection& selection, const RdmsOptions& options, bool show_progress) {
  options.Check();
  selection.Check();
  GEOSEM_CHECK(scene.has_labels(), "mesh: has no vertex or face labels, so its semantics cannot be rendered");
  std::vector<int> cams = selection.cams.empty() ? sequence.cameras() : selection.cams;
  const std::vector<int> have = sequence.cameras();
  std::vector<std::pair<int, int>> views;
  for (int c : cams) {
    GEOSEM_CHECK(std::find(have.begin(), have.end(), c) != have.end(), sequence.dir(), ": has no vcam_", c,
                 " folder");
    const std::vector<int> frames = sequence.frames(c);
    for (size_t i = 0; i < frames.size(); i += selection.frame_step)
      if (sequence.Has(c, frames[i], io::kLabelSuffix) && sequence.Has(c, frames[i], io::kImageSuffix))
        views.emplace_back(c, frames[i]);
  }
  GEOSEM_CHECK(!views.empty(), sequence.dir(), ": no selected view has both a ", io::kImageSuffix, " image and a ",
               io::kLabelSuffix, " label image");
  ConfusionMatrix m(options.semantic);
  RdmsSemantic r;
  uint64_t covered = 0;
  Progress progress("eval views", views.size(), "views", show_progress);
  for (const auto& [cam, frame] : views) {
    io::ViewParts parts;
    parts.rgb = false;
    parts.depth = false;
    const View v = sequence.LoadView(cam, frame, parts);
    const std::string where = sequence.Path(cam, frame, io::kLabelSuffix);
    covered += AccumulateRenderedLabels(scene, v.camera, v.cam_from_world, v.labels, options, &m, where.c_str());
    ++r.views;
    progress.Advance();
  }
  progress.Finish();
  r.scores = m.Scores();
  r.pixels = r.scores.total;
  r.accuracy = r.scores.overall_accuracy;
  r.coverage = r.pixels ? static_cast<double>(covered) / r.pixels : std::numeric_limits<double>::quiet_NaN();
  return r;
}

}  // namespace geosem::eval
