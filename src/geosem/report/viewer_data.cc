#include "geosem/report/viewer_data.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/eval/class_colors.h"
#include "geosem/eval/mesh_metrics.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/ply.h"

namespace geosem::report {

void ViewerDataOptions::Check() const {
  GEOSEM_CHECK(max_faces >= 100, "report: max_faces must be >= 100, got ", max_faces);
  GEOSEM_CHECK(lod_faces == 0 || lod_faces >= 100, "report: lod_faces must be 0 or >= 100, got ", lod_faces);
  GEOSEM_CHECK(max_gt_points >= 1, "report: max_gt_points must be >= 1, got ", max_gt_points);
  GEOSEM_CHECK(scale_max_m > 0 && std::isfinite(scale_max_m), "report: heat-map scale must be > 0 m, got ",
               scale_max_m);
}

namespace {

double MeshArea(const TriangleMesh& m) {
  double a = 0;
  for (const auto& f : m.faces)
    a += 0.5 * (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]).norm();
  return a;
}

// One clustering pass at cell size `cell`.
TriangleMesh Cluster(const TriangleMesh& m, double cell) {
  TriangleMesh out;
  std::unordered_map<int64_t, int> cell_of;
  cell_of.reserve(m.vertices.size());
  std::vector<int> remap(m.vertices.size());
  std::vector<Eigen::Vector3d> sum;
  std::vector<int> count;
  const bool vc = !m.vertex_colors.empty(), vl = !m.vertex_labels.empty();
  for (size_t i = 0; i < m.vertices.size(); ++i) {
    const Eigen::Vector3f& p = m.vertices[i];
    const int64_t x = static_cast<int64_t>(std::floor(p.x() / cell)) & 0x1FFFFF;
    const int64_t y = static_cast<int64_t>(std::floor(p.y() / cell)) & 0x1FFFFF;
    const int64_t z = static_cast<int64_t>(std::floor(p.z() / cell)) & 0x1FFFFF;
    const int64_t key = (x << 42) | (y << 21) | z;
    auto [it, inserted] = cell_of.emplace(key, static_cast<int>(sum.size()));
    if (inserted) {
      sum.emplace_back(Eigen::Vector3d::Zero());
      count.push_back(0);
      if (vc) out.vertex_colors.push_back(m.vertex_colors[i]);
      if (vl) out.vertex_labels.push_back(m.vertex_labels[i]);
    }
    remap[i] = it->second;
    sum[it->second] += p.cast<double>();
    ++count[it->second];
  }
  out.vertices.resize(sum.size());
  for (size_t c = 0; c < sum.size(); ++c) out.vertices[c] = (sum[c] / count[c]).cast<float>();
  std::unordered_set<uint64_t> seen;
  seen.reserve(m.faces.size());
  const bool fc = !m.face_colors.empty(), fl = !m.face_labels.empty();
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const int a = remap[m.faces[f][0]], b = remap[m.faces[f][1]], c = remap[m.faces[f][2]];
    if (a == b || b == c || a == c) continue;
    // Same triangle, either orientation: key on the sorted triple.
    int s[3] = {a, b, c};
    std::sort(s, s + 3);
    const uint64_t key = (static_cast<uint64_t>(s[0]) * 1000003ULL + static_cast<uint64_t>(s[1])) * 1000033ULL +
                         static_cast<uint64_t>(s[2]);
    if (!seen.insert(key).second) continue;
    out.faces.emplace_back(a, b, c);
    if (fc) out.face_colors.push_back(m.face_colors[f]);
    if (fl) out.face_labels.push_back(m.face_labels[f]);
  }
  return out;
}

Eigen::Vector3f BoxMin(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  for (const auto& p : a) lo = lo.cwiseMin(p);
  for (const auto& p : b) lo = lo.cwiseMin(p);
  return lo.allFinite() ? lo : Eigen::Vector3f::Zero();
}
Eigen::Vector3f BoxMax(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  Eigen::Vector3f hi = Eigen::Vector3f::Constant(-std::numeric_limits<float>::infinity());
  for (const auto& p : a) hi = hi.cwiseMax(p);
  for (const auto& p : b) hi = hi.cwiseMax(p);
  return hi.allFinite() ? hi : Eigen::Vector3f::Zero();
}

void Align4(std::vector<uint8_t>* blob) {
  while (blob->size() % 4) blob->push_back(0);
}
template <typename T>
int64_t Append(std::vector<uint8_t>* blob, const T* data, size_t count) {
  Align4(blob);
  const int64_t at = static_cast<int64_t>(blob->size());
  blob->resize(blob->size() + count * sizeof(T));
  if (count) std::memcpy(blob->data() + at, data, count * sizeof(T));
  return at;
}

std::vector<uint16_t> Quantise(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3f& lo,
                               const Eigen::Vector3f& hi) {
  std::vector<uint16_t> q(pts.size() * 3);
  const Eigen::Vector3f ext = (hi - lo).cwiseMax(Eigen::Vector3f::Constant(1e-9f));
  for (size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const float t = std::clamp((pts[i][k] - lo[k]) / ext[k], 0.f, 1.f);
      q[3 * i + k] = static_cast<uint16_t>(std::lround(t * 65535.f));
    }
  return q;
}

std::vector<Eigen::Vector3f> Dequantise(const uint8_t* data, size_t n, const Eigen::Vector3f& lo,
                                        const Eigen::Vector3f& hi) {
  std::vector<Eigen::Vector3f> out(n);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      uint16_t q;
      std::memcpy(&q, data + (3 * i + k) * 2, 2);
      out[i][k] = lo[k] + (hi[k] - lo[k]) * (q / 65535.f);
    }
  return out;
}

}  // namespace

TriangleMesh DecimateMesh(const TriangleMesh& mesh, size_t max_faces) {
  GEOSEM_CHECK(max_faces >= 1, "DecimateMesh: max_faces must be >= 1");
  if (mesh.faces.size() <= max_faces) return mesh;
  const double area = MeshArea(mesh);
  // A regular triangulation has ~2 triangles per vertex: aim for max_faces / 2 cells on the surface.
  double cell = std::max(1e-6, 0.8 * std::sqrt(std::max(area, 1e-12) / (0.5 * static_cast<double>(max_faces))));
  for (int iter = 0; iter < 60; ++iter, cell *= 1.15) {
    TriangleMesh out = Cluster(mesh, cell);
    if (out.faces.size() <= max_faces) return out;
  }
  GEOSEM_CHECK(false, "DecimateMesh: could not reach ", max_faces, " faces from ", mesh.faces.size());
  return {};
}

ViewerMesh MakeViewerMesh(TriangleMesh mesh, const PointCloud* mesh_to_gt, const PointCloud* gt_to_mesh,
                          const ViewerDataOptions& options) {
  options.Check();
  ViewerMesh v;
  v.scale_max_m = options.scale_max_m;
  v.full_vertices = mesh.vertices.size();
  v.full_faces = mesh.faces.size();
  if (mesh.vertex_labels.empty() && mesh.face_labels.empty()) eval::LabelsFromClassColors(&mesh, "report mesh");
  if (mesh.vertex_labels.empty()) {
    mesh.vertex_labels.assign(mesh.vertices.size(), ClassTable::kUnknown);
    if (!mesh.face_labels.empty()) {
      std::vector<char> set(mesh.vertices.size(), 0);
      for (size_t f = 0; f < mesh.faces.size(); ++f)
        for (int k = 0; k < 3; ++k) {
          const int vi = mesh.faces[f][k];
          if (!set[vi]) mesh.vertex_labels[vi] = mesh.face_labels[f], set[vi] = 1;
        }
    }
  }
  v.mesh = DecimateMesh(mesh, options.max_faces);
  if (options.lod_faces > 0 && v.mesh.faces.size() > 2 * options.lod_faces)
    v.lod = DecimateMesh(v.mesh, options.lod_faces);
  if (mesh_to_gt && !mesh_to_gt->points.empty() && mesh_to_gt->scalars.size() == mesh_to_gt->points.size()) {
    eval::PointIndex index(mesh_to_gt->points);
    auto errors = [&](const std::vector<Eigen::Vector3f>& pts) {
      const std::vector<int64_t> nn = index.NearestIndices(pts);
      std::vector<float> e(nn.size());
      for (size_t i = 0; i < nn.size(); ++i)
        e[i] = nn[i] < 0 ? std::numeric_limits<float>::quiet_NaN() : mesh_to_gt->scalars[nn[i]];
      return e;
    };
    v.vertex_error = errors(v.mesh.vertices);
    if (!v.lod.faces.empty()) v.lod_vertex_error = errors(v.lod.vertices);
  }
  if (gt_to_mesh && !gt_to_mesh->points.empty() && gt_to_mesh->scalars.size() == gt_to_mesh->points.size()) {
    v.full_gt_points = gt_to_mesh->points.size();
    const size_t n = gt_to_mesh->points.size();
    const size_t keep = std::min(n, options.max_gt_points);
    v.gt_points.reserve(keep);
    v.gt_error.reserve(keep);
    for (size_t i = 0; i < keep; ++i) {
      const size_t j = static_cast<size_t>((static_cast<double>(i) * n) / keep);
      v.gt_points.push_back(gt_to_mesh->points[j]);
      v.gt_error.push_back(gt_to_mesh->scalars[j]);
    }
  }
  return v;
}

uint8_t QuantiseError(float d, float scale_max_m) {
  if (!std::isfinite(d)) return 255;
  return static_cast<uint8_t>(std::lround(std::clamp(d / scale_max_m, 0.f, 1.f) * 254.f));
}
float DequantiseError(uint8_t q, float scale_max_m) {
  if (q == 255) return std::numeric_limits<float>::quiet_NaN();
  return q / 254.f * scale_max_m;
}

namespace {
// Positions, indices, vertex labels, face labels (face labels default to the first vertex's).
void AppendMesh(std::vector<uint8_t>* blob, const TriangleMesh& m, const BlobLayout& box, int64_t* positions,
                int64_t* indices, int64_t* vertex_labels, int64_t* face_labels) {
  const std::vector<uint16_t> pos = Quantise(m.vertices, box.box_min, box.box_max);
  *positions = Append(blob, pos.data(), pos.size());
  std::vector<uint32_t> idx(m.faces.size() * 3);
  for (size_t f = 0; f < m.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) idx[3 * f + k] = static_cast<uint32_t>(m.faces[f][k]);
  *indices = Append(blob, idx.data(), idx.size());
  *vertex_labels = Append(blob, m.vertex_labels.data(), m.vertex_labels.size());
  std::vector<uint8_t> fl(m.faces.size());
  for (size_t f = 0; f < m.faces.size(); ++f)
    fl[f] = !m.face_labels.empty() ? m.face_labels[f] : m.vertex_labels[m.faces[f][0]];
  *face_labels = Append(blob, fl.data(), fl.size());
}
int64_t AppendErrors(std::vector<uint8_t>* blob, const std::vector<float>& e, float scale_max_m) {
  std::vector<uint8_t> q(e.size());
  for (size_t i = 0; i < q.size(); ++i) q[i] = QuantiseError(e[i], scale_max_m);
  return Append(blob, q.data(), q.size());
}
}  // namespace

std::vector<uint8_t> PackViewerBlob(const ViewerMesh& v, BlobLayout* layout) {
  GEOSEM_CHECK(layout != nullptr, "PackViewerBlob: layout is null");
  const TriangleMesh& m = v.mesh;
  GEOSEM_CHECK(m.vertex_labels.size() == m.vertices.size(), "PackViewerBlob: vertex labels missing");
  *layout = {};
  layout->box_min = BoxMin(m.vertices, v.gt_points);
  layout->box_max = BoxMax(m.vertices, v.gt_points);
  std::vector<uint8_t> blob;
  AppendMesh(&blob, m, *layout, &layout->positions, &layout->indices, &layout->vertex_labels, &layout->face_labels);
  if (!v.vertex_error.empty()) layout->vertex_error = AppendErrors(&blob, v.vertex_error, v.scale_max_m);
  if (!v.gt_points.empty()) {
    const std::vector<uint16_t> g = Quantise(v.gt_points, layout->box_min, layout->box_max);
    layout->gt_points = Append(&blob, g.data(), g.size());
    std::vector<uint8_t> q(v.gt_error.size());
    for (size_t i = 0; i < q.size(); ++i) q[i] = QuantiseError(v.gt_error[i], v.scale_max_m);
    layout->gt_error = Append(&blob, q.data(), q.size());
  }
  if (!v.lod.faces.empty()) {
    GEOSEM_CHECK(v.lod.vertex_labels.size() == v.lod.vertices.size(), "PackViewerBlob: LOD vertex labels missing");
    for (const auto& p : v.lod.vertices)
      GEOSEM_CHECK(((p - layout->box_min).array() >= -1e-4f).all() && ((p - layout->box_max).array() <= 1e-4f).all(),
                   "PackViewerBlob: LOD vertex outside the mesh's box");
    AppendMesh(&blob, v.lod, *layout, &layout->lod_positions, &layout->lod_indices, &layout->lod_vertex_labels,
               &layout->lod_face_labels);
    if (!v.lod_vertex_error.empty()) layout->lod_vertex_error = AppendErrors(&blob, v.lod_vertex_error, v.scale_max_m);
  }
  Align4(&blob);
  layout->bytes = blob.size();
  return blob;
}

ViewerMesh UnpackViewerBlob(const std::vector<uint8_t>& blob, const BlobLayout& l, size_t nv, size_t nf,
                            size_t ng, float scale_max_m, size_t lod_nv, size_t lod_nf) {
  GEOSEM_CHECK(blob.size() == l.bytes, "UnpackViewerBlob: blob has ", blob.size(), " bytes, layout says ", l.bytes);
  auto need = [&](int64_t at, size_t bytes) {
    GEOSEM_CHECK(at >= 0 && static_cast<size_t>(at) + bytes <= blob.size(), "UnpackViewerBlob: array at ", at,
                 " (", bytes, " bytes) outside the blob");
  };
  auto mesh = [&](int64_t positions, int64_t indices, int64_t vertex_labels, int64_t face_labels, size_t nv,
                  size_t nf, TriangleMesh* m) {
    need(positions, nv * 6);
    m->vertices = Dequantise(blob.data() + positions, nv, l.box_min, l.box_max);
    need(indices, nf * 12);
    m->faces.resize(nf);
    for (size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        uint32_t i;
        std::memcpy(&i, blob.data() + indices + (3 * f + k) * 4, 4);
        GEOSEM_CHECK(i < nv, "UnpackViewerBlob: face ", f, " index ", i, " >= ", nv);
        m->faces[f][k] = static_cast<int>(i);
      }
    need(vertex_labels, nv);
    m->vertex_labels.assign(blob.begin() + vertex_labels, blob.begin() + vertex_labels + nv);
    need(face_labels, nf);
    m->face_labels.assign(blob.begin() + face_labels, blob.begin() + face_labels + nf);
  };
  auto errors = [&](int64_t at, size_t n, std::vector<float>* e) {
    need(at, n);
    for (size_t i = 0; i < n; ++i) e->push_back(DequantiseError(blob[at + i], scale_max_m));
  };
  ViewerMesh v;
  v.scale_max_m = scale_max_m;
  mesh(l.positions, l.indices, l.vertex_labels, l.face_labels, nv, nf, &v.mesh);
  if (l.vertex_error >= 0) errors(l.vertex_error, nv, &v.vertex_error);
  if (l.gt_points >= 0) {
    need(l.gt_points, ng * 6);
    need(l.gt_error, ng);
    v.gt_points = Dequantise(blob.data() + l.gt_points, ng, l.box_min, l.box_max);
    for (size_t i = 0; i < ng; ++i) v.gt_error.push_back(DequantiseError(blob[l.gt_error + i], scale_max_m));
  }
  if (l.lod_positions >= 0) {
    mesh(l.lod_positions, l.lod_indices, l.lod_vertex_labels, l.lod_face_labels, lod_nv, lod_nf, &v.lod);
    if (l.lod_vertex_error >= 0) errors(l.lod_vertex_error, lod_nv, &v.lod_vertex_error);
  }
  return v;
}

static const char kB64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

std::string Base64Encode(const uint8_t* data, size_t size) {
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const uint32_t n = (uint32_t(data[i]) << 16) | (uint32_t(data[i + 1]) << 8) | data[i + 2];
    out += kB64[(n >> 18) & 63];
    out += kB64[(n >> 12) & 63];
    out += kB64[(n >> 6) & 63];
    out += kB64[n & 63];
  }
  if (i < size) {
    uint32_t n = uint32_t(data[i]) << 16;
    if (i + 1 < size) n |= uint32_t(data[i + 1]) << 8;
    out += kB64[(n >> 18) & 63];
    out += kB64[(n >> 12) & 63];
    out += i + 1 < size ? kB64[(n >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::vector<uint8_t> Base64Decode(const std::string& text) {
  GEOSEM_CHECK(text.size() % 4 == 0, "Base64Decode: length ", text.size(), " is not a multiple of 4");
  int rev[256];
  std::fill(rev, rev + 256, -1);
  for (int i = 0; i < 64; ++i) rev[static_cast<uint8_t>(kB64[i])] = i;
  std::vector<uint8_t> out;
  out.reserve(text.size() / 4 * 3);
  for (size_t i = 0; i < text.size(); i += 4) {
    int v[4];
    int pad = 0;
    for (int k = 0; k < 4; ++k) {
      const char c = text[i + k];
      if (c == '=' && i + 4 == text.size() && k >= 2) {
        v[k] = 0;
        ++pad;
        continue;
      }
      GEOSEM_CHECK(pad == 0 && rev[static_cast<uint8_t>(c)] >= 0, "Base64Decode: bad character at ", i + k);
      v[k] = rev[static_cast<uint8_t>(c)];
    }
    const uint32_t n = (v[0] << 18) | (v[1] << 12) | (v[2] << 6) | v[3];
    out.push_back((n >> 16) & 255);
    if (pad < 2) out.push_back((n >> 8) & 255);
    if (pad < 1) out.push_back(n & 255);
  }
  return out;
}

std::string ViewerDataScript(int index, const ViewerMesh& v, const nlohmann::json& meta) {
  BlobLayout l;
  const std::vector<uint8_t> blob = PackViewerBlob(v, &l);
  nlohmann::json j = meta;
  j["vertices"] = v.mesh.vertices.size();
  j["faces"] = v.mesh.faces.size();
  j["full_vertices"] = v.full_vertices;
  j["full_faces"] = v.full_faces;
  j["lod_vertices"] = v.lod.vertices.size();
  j["lod_faces"] = v.lod.faces.size();
  j["gt_points"] = v.gt_points.size();
  j["full_gt_points"] = v.full_gt_points;
  j["scale_max_m"] = v.scale_max_m;
  j["box_min"] = {l.box_min.x(), l.box_min.y(), l.box_min.z()};
  j["box_max"] = {l.box_max.x(), l.box_max.y(), l.box_max.z()};
  j["layout"] = {{"positions", l.positions},     {"indices", l.indices},       {"vertex_labels", l.vertex_labels},
                 {"face_labels", l.face_labels}, {"vertex_error", l.vertex_error}, {"gt_points", l.gt_points},
                 {"gt_error", l.gt_error},       {"lod_positions", l.lod_positions},
                 {"lod_indices", l.lod_indices}, {"lod_vertex_labels", l.lod_vertex_labels},
                 {"lod_face_labels", l.lod_face_labels}, {"lod_vertex_error", l.lod_vertex_error},
                 {"bytes", l.bytes}};
  std::string s = "window.GEOSEM_RUNS = window.GEOSEM_RUNS || [];\nwindow.GEOSEM_RUNS[" + std::to_string(index) +
                  "] = " + j.dump() + ";\nwindow.GEOSEM_RUNS[" + std::to_string(index) + "].blob = \"";
  s += Base64Encode(blob.data(), blob.size());
  s += "\";\n";
  return s;
}

bool WriteHeatMeshPly(const std::string& path, const ViewerMesh& v) {
  if (v.vertex_error.empty()) return false;
  TriangleMesh m;
  m.vertices = v.mesh.vertices;
  m.faces = v.mesh.faces;
  m.vertex_labels = v.mesh.vertex_labels;
  m.vertex_colors.resize(m.vertices.size());
  for (size_t i = 0; i < m.vertices.size(); ++i) m.vertex_colors[i] = eval::ErrorColor(v.vertex_error[i], v.scale_max_m);
  io::WritePlyMesh(path, m);
  return true;
}

bool WriteGtHeatCloudPly(const std::string& path, const ViewerMesh& v) {
  if (v.gt_points.empty()) return false;
  eval::WriteHeatmapPly(path, v.gt_points, v.gt_error, v.scale_max_m);
  return true;
}

}  // namespace geosem::report
