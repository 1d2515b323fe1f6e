#include "geosem/eval/mesh_scene.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "geosem/core/error.h"
#include "geosem/core/parallel.h"

namespace geosem::eval {

namespace {

Eigen::Vector3d ClosestOnSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (!(len2 > 0)) return a;
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return a + t * ab;
}

}  // namespace

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a;
  const double cross2 = ab.cross(ac).squaredNorm();
  if (!(cross2 > 1e-24 * ab.squaredNorm() * ac.squaredNorm()) || !(cross2 > 0)) {
    // Degenerate (collinear or repeated vertices): the closest point lies on one of the edges.
    Eigen::Vector3d best = ClosestOnSegment(p, a, b);
    double best_d2 = (best - p).squaredNorm();
    for (const Eigen::Vector3d& q : {ClosestOnSegment(p, b, c), ClosestOnSegment(p, c, a)}) {
      const double d2 = (q - p).squaredNorm();
      if (d2 < best_d2) best = q, best_d2 = d2;
    }
    return best;
  }
  // Region tests in terms of dot products of the edges with the vectors from each vertex to p.
  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;  // vertex region a
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;  // vertex region b
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;  // edge region ab
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;  // vertex region c
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;  // edge region ac
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {  // edge region bc
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return b + w * (c - b);
  }
  // Inside the face: barycentric coordinates from the (signed) sub-areas.
  const double inv = 1.0 / (va + vb + vc);
  return a + ab * (vb * inv) + ac * (vc * inv);
}

void RenderOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(near_m) && near_m >= 0, "RenderOptions.near_m: expected a finite value >= 0, got ",
               near_m);
  GEOSEM_CHECK(threads >= 0, "RenderOptions.threads: expected >= 0 (0 = all cores), got ", threads);
}

struct MeshScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

struct PointQueryState {
  const std::vector<Eigen::Vector3f>* vertices;
  const std::vector<Eigen::Vector3i>* faces;
  Eigen::Vector3d p;
  double best_d2;
  int64_t face;
  Eigen::Vector3d point;
};

bool PointQueryCallback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<PointQueryState*>(args->userPtr);
  const Eigen::Vector3i& f = (*s->faces)[args->primID];
  const auto& v = *s->vertices;
  const Eigen::Vector3d q = ClosestPointOnTriangle(s->p, v[f[0]].cast<double>(), v[f[1]].cast<double>(),
                                                   v[f[2]].cast<double>());
  const double d2 = (q - s->p).squaredNorm();
  if (d2 < s->best_d2 || (d2 == s->best_d2 && static_cast<int64_t>(args->primID) < s->face)) {
    s->best_d2 = d2;
    s->face = args->primID;
    s->point = q;
    // Shrink the search sphere; round up so that float rounding never culls a closer triangle.
    const float r = std::nextafter(static_cast<float>(std::sqrt(d2)), std::numeric_limits<float>::infinity());
    if (r < args->query->radius) {
      args->query->radius = r;
      return true;
    }
  }
  return false;
}

}  // namespace

MeshScene::MeshScene(const TriangleMesh& mesh, const std::string& where) : impl_(std::make_unique<Impl>()) {
  GEOSEM_CHECK(!mesh.faces.empty(), where, ": the mesh has no faces (a triangle mesh is required)");
  const int64_t nv = static_cast<int64_t>(mesh.vertices.size());
  for (size_t i = 0; i < mesh.faces.size(); ++i) {
    const auto& f = mesh.faces[i];
    for (int k = 0; k < 3; ++k)
      GEOSEM_CHECK(f[k] >= 0 && f[k] < nv, where, ": face ", i, " has vertex index ", f[k], " (the mesh has ", nv,
                   " vertices)");
  }
  GEOSEM_CHECK(mesh.face_labels.empty() || mesh.face_labels.size() == mesh.faces.size(), where, ": ",
               mesh.face_labels.size(), " face labels for ", mesh.faces.size(), " faces");
  GEOSEM_CHECK(mesh.vertex_labels.empty() || mesh.vertex_labels.size() == mesh.vertices.size(), where, ": ",
               mesh.vertex_labels.size(), " vertex labels for ", mesh.vertices.size(), " vertices");
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    GEOSEM_CHECK(mesh.vertices[i].allFinite(), where, ": vertex ", i, " is not finite");
  vertices_ = mesh.vertices;
  faces_ = mesh.faces;
  face_labels_ = mesh.face_labels;
  vertex_labels_ = mesh.vertex_labels;

  impl_->device = rtcNewDevice(nullptr);
  GEOSEM_CHECK(impl_->device, where, ": cannot create an Embree device (error ", int(rtcGetDeviceError(nullptr)), ")");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), vertices_.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                            3 * sizeof(unsigned), faces_.size()));
  GEOSEM_CHECK(vb && ib, where, ": Embree could not allocate buffers for ", vertices_.size(), " vertices and ",
               faces_.size(), " faces");
  for (size_t i = 0; i < vertices_.size(); ++i)
    for (int k = 0; k < 3; ++k) vb[3 * i + k] = vertices_[i][k];
  for (size_t i = 0; i < faces_.size(); ++i)
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(faces_[i][k]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
  const RTCError err = rtcGetDeviceError(impl_->device);
  GEOSEM_CHECK(err == RTC_ERROR_NONE, where, ": Embree failed to build the BVH (error ", int(err), ")");
}

MeshScene::~MeshScene() = default;

ClosestResult MeshScene::Closest(const Eigen::Vector3f& p, float max_distance) const {
  PointQueryState s{&vertices_, &faces_, p.cast<double>(), std::numeric_limits<double>::infinity(), -1,
                    Eigen::Vector3d::Zero()};
  RTCPointQuery q;
  q.x = p.x();
  q.y = p.y();
  q.z = p.z();
  q.time = 0;
  q.radius = max_distance;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &q, &ctx, PointQueryCallback, &s);
  ClosestResult r;
  if (s.face >= 0) {
    const double d = std::sqrt(s.best_d2);
    if (d <= max_distance) {
      r.distance = static_cast<float>(d);
      r.face = s.face;
      r.point = s.point.cast<float>();
    }
  }
  return r;
}

std::vector<float> MeshScene::Distances(const std::vector<Eigen::Vector3f>& points, int threads) const {
  std::vector<float> out(points.size());
  ParallelFor(points.size(), threads, 1024, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) out[i] = Closest(points[i]).distance;
  });
  return out;
}

RenderedView MeshScene::Render(const PinholeCamera& camera, const Rigid3d& cam_from_world,
                               const RenderOptions& options) const {
  camera.Check("MeshScene::Render camera");
  options.Check();
  const int w = camera.width, h = camera.height;
  RenderedView out;
  out.labels = LabelImage(w, h, options.miss_label);
  out.depth = DepthImage(w, h, 0.0f);
  out.face_index = Image<int32_t>(w, h, -1);
  const Eigen::Matrix3d world_from_cam_R = cam_from_world.R().transpose();
  const Eigen::Vector3d origin = CameraCenterInWorld(cam_from_world);
  ParallelFor(static_cast<size_t>(h), options.threads, 4, [&](size_t y0, size_t y1) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t yy = y0; yy < y1; ++yy) {
      const int y = static_cast<int>(yy);
      for (int x = 0; x < w; ++x) {
        // Direction with unit z in the camera frame: the hit distance t is the z-depth.
        const Eigen::Vector3d d_cam((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0);
        const Eigen::Vector3d d = world_from_cam_R * d_cam;
        RTCRayHit rh;
        rh.ray.org_x = static_cast<float>(origin.x());
        rh.ray.org_y = static_cast<float>(origin.y());
        rh.ray.org_z = static_cast<float>(origin.z());
        rh.ray.dir_x = static_cast<float>(d.x());
        rh.ray.dir_y = static_cast<float>(d.y());
        rh.ray.dir_z = static_cast<float>(d.z());
        rh.ray.tnear = options.near_m;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.time = 0;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(impl_->scene, &ctx, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
        const unsigned f = rh.hit.primID;
        out.depth(x, y) = rh.ray.tfar;
        out.face_index(x, y) = static_cast<int32_t>(f);
        uint8_t label = ClassTable::kUnknown;
        if (!face_labels_.empty()) {
          label = face_labels_[f];
        } else if (!vertex_labels_.empty()) {
          // Embree: hit = (1-u-v) * v0 + u * v1 + v * v2.
          const float bu = rh.hit.u, bv = rh.hit.v, b0 = 1.0f - bu - bv;
          const int k = (b0 >= bu && b0 >= bv) ? 0 : (bu >= bv ? 1 : 2);
          label = vertex_labels_[faces_[f][k]];
        }
        out.labels(x, y) = label;
      }
    }
  });
  return out;
}

double MeshScene::Area() const {
  double a = 0;
  for (const auto& f : faces_) {
    const Eigen::Vector3d p0 = vertices_[f[0]].cast<double>();
    a += 0.5 * (vertices_[f[1]].cast<double>() - p0).cross(vertices_[f[2]].cast<double>() - p0).norm();
  }
  return a;
}

}  // namespace geosem::eval
