#include "geosem/maptools/map_tools.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <fstream>

#include <tbb/parallel_for.h>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/point_index.h"
#include "geosem/map/map_io.h"

namespace geosem::maptools {

namespace {

Eigen::Vector3i VoxelIndex(const TsdfMap& map, int32_t slot, int i) {
  return map.block_index(slot) * TsdfMap::kBlockSide + Eigen::Vector3i(i % 8, (i / 8) % 8, i / 64);
}

}  // namespace

MapSummary SummarizeMap(const TsdfMap& map) {
  MapSummary s;
  s.blocks = static_cast<size_t>(map.num_blocks());
  s.voxels_allocated = map.num_voxels_allocated();
  s.memory_bytes = map.memory_bytes();
  s.bytes_per_voxel = map.bytes_per_voxel();
  s.class_ids = map.class_ids();
  s.class_voxels.assign(map.class_ids().size(), 0);
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max());
  Eigen::Vector3i hi = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
  for (int32_t slot = 0; slot < map.num_blocks(); ++slot) {
    const uint16_t* w = map.weight(slot);
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      if (w[i] == 0) continue;
      ++s.voxels_observed;
      const Eigen::Vector3i v = VoxelIndex(map, slot, i);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
      const int c = map.ArgmaxChannel(slot, i);
      if (c >= 0) ++s.class_voxels[c];
      else ++s.voxels_without_class;
    }
  }
  if (s.voxels_observed > 0) {
    s.min = lo.cast<double>() * map.voxel_size();
    s.max = hi.cast<double>() * map.voxel_size();
  }
  s.voxel_data_crc32 = WriteMapBytes(map, "", nullptr);  // no copy of the map
  return s;
}

TriangleMesh MeshMap(const TsdfMap& map, double min_weight, const MeshOptions& options,
                     const std::vector<uint8_t>& classes) {
  TsdfMap copy(map);
  FilterLowWeightVoxels(&copy, min_weight);
  // The pipeline's incremental mesher, so the result is the mesh `geosem run` assembles; every
  // block, whatever its dirty flag (a live map meshed incrementally has them cleared).
  IncrementalMesher mesher(options);
  mesher.UpdateAll(copy);
  TriangleMesh mesh = mesher.Assemble();
  if (classes.empty()) return mesh;
  auto wanted = [&](uint8_t id) { return std::find(classes.begin(), classes.end(), id) != classes.end(); };
  TriangleMesh out;
  std::vector<int> remap(mesh.num_vertices(), -1);
  const bool vcol = mesh.vertex_colors.size() == mesh.num_vertices();
  for (size_t f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3i& t = mesh.faces[f];
    if (!wanted(mesh.vertex_labels[t[0]]) || !wanted(mesh.vertex_labels[t[1]]) || !wanted(mesh.vertex_labels[t[2]]))
      continue;
    Eigen::Vector3i nt;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[t[k]];
      if (r < 0) {
        r = static_cast<int>(out.vertices.size());
        out.vertices.push_back(mesh.vertices[t[k]]);
        out.vertex_labels.push_back(mesh.vertex_labels[t[k]]);
        if (vcol) out.vertex_colors.push_back(mesh.vertex_colors[t[k]]);
        if (mesh.vertex_confidence.size() == mesh.num_vertices()) out.vertex_confidence.push_back(mesh.vertex_confidence[t[k]]);
      }
      nt[k] = r;
    }
    out.faces.push_back(nt);
    if (mesh.face_labels.size() == mesh.num_faces()) out.face_labels.push_back(mesh.face_labels[f]);
    if (mesh.face_colors.size() == mesh.num_faces()) out.face_colors.push_back(mesh.face_colors[f]);
  }
  return out;
}

void MergeInto(TsdfMap* into, const TsdfMap& other, double max_weight, const std::string& what) {
  GEOSEM_CHECK(into->voxel_size() == other.voxel_size(), what, ": voxel size ", other.voxel_size(), " m, the first map's is ",
               into->voxel_size(), " m: maps of different voxel sizes cannot be merged");
  GEOSEM_CHECK(into->class_ids() == other.class_ids(), what, ": another class table (", other.num_classes(),
               " classes, the first map has ", into->num_classes(), ")");
  GEOSEM_CHECK(into->semantic_fusion() == other.semantic_fusion(), what, ": classes fused by ",
               SemanticFusionName(other.semantic_fusion()), ", the first map's by ", SemanticFusionName(into->semantic_fusion()));
  GEOSEM_CHECK(std::isfinite(max_weight) && max_weight >= 1, "merge: the weight cap must be >= 1 observation, got ", max_weight);
  const float maxw = static_cast<float>(std::floor(max_weight * TsdfMap::kWeightUnits + 0.5));
  const int C = into->num_classes();
  const bool bayes = into->semantic_fusion() == SemanticFusion::kBayesian;
  for (int32_t so : other.SortedSlots()) {
    // Every block of `other` is allocated, observed or not, as integrating its frames would have.
    const uint16_t* wb = other.weight(so);
    const int32_t sa = into->AllocateBlock(other.block_key(so));
    int16_t* da = into->distance(sa);
    uint16_t* wa = into->weight(sa);
    uint16_t* swa = into->sem_weight(sa);
    uint8_t* va = into->views(sa);
    const uint8_t* vb = other.views(so);
    uint16_t* sca = C > 0 ? into->scores(sa) : nullptr;
    const int16_t* db = other.distance(so);
    const uint16_t* swb = other.sem_weight(so);
    const uint16_t* scb = C > 0 ? other.scores(so) : nullptr;
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      if (wb[i] == 0) continue;
      va[i] = static_cast<uint8_t>(std::min(255, va[i] + vb[i]));  // the views of both
      const float W0 = wa[i], w = wb[i];
      if (W0 == 0) {
        da[i] = db[i];
        wa[i] = wb[i];
      } else {
        da[i] = static_cast<int16_t>(std::lround((W0 * da[i] + w * db[i]) / (W0 + w)));
        wa[i] = static_cast<uint16_t>(std::min(W0 + w, maxw));
      }
      if (C == 0 || swb[i] == 0) continue;
      uint16_t* s = sca + static_cast<size_t>(i) * C;
      const uint16_t* t = scb + static_cast<size_t>(i) * C;
      const float S0 = swa[i], sw = swb[i];
      if (S0 == 0) {
        std::copy(t, t + C, s);
      } else if (!bayes) {
        for (int c = 0; c < C; ++c)
          s[c] = static_cast<uint16_t>(std::min(65535, static_cast<int>((S0 * s[c] + sw * t[c]) / (S0 + sw) + 0.5f)));
      } else {
        float L[64];
        float m = -std::numeric_limits<float>::infinity();
        for (int c = 0; c < C; ++c) {
          L[c] = (s[c] - TsdfMap::kScoreOne) / TsdfMap::kLogScoreUnits + (t[c] - TsdfMap::kScoreOne) / TsdfMap::kLogScoreUnits;
          m = std::max(m, L[c]);
        }
        for (int c = 0; c < C; ++c)
          s[c] = static_cast<uint16_t>(std::max(0L, std::lround(TsdfMap::kScoreOne + TsdfMap::kLogScoreUnits * (L[c] - m))));
      }
      swa[i] = static_cast<uint16_t>(std::min(S0 + sw, maxw));
    }
    into->SetDirty(sa);
  }
}

namespace {
void AddToRaster(const Eigen::Vector3f& v, uint8_t label, ClassRaster* r) {
  const double fx = (v.x() - r->origin_x) / r->resolution, fy = (v.y() - r->origin_y) / r->resolution;
  if (!(fx >= 0 && fy >= 0)) return;
  const int ix = std::min(r->width - 1, static_cast<int>(fx));
  const int iy = std::min(r->height - 1, static_cast<int>(fy));
  if (fx >= r->width + 1e-6 || fy >= r->height + 1e-6) return;
  const size_t cell = static_cast<size_t>(r->height - 1 - iy) * r->width + ix;
  if (std::isnan(r->heights[cell]) || v.z() > r->heights[cell]) {
    r->heights[cell] = v.z();
    r->labels[cell] = label;
  }
}
}  // namespace

ClassRaster RasterizeOnGrid(const std::vector<Eigen::Vector3f>& points, const std::vector<uint8_t>& labels,
                            const ClassRaster& grid) {
  ClassRaster r;
  r.width = grid.width;
  r.height = grid.height;
  r.resolution = grid.resolution;
  r.origin_x = grid.origin_x;
  r.origin_y = grid.origin_y;
  r.labels.assign(static_cast<size_t>(r.width) * r.height, 0);
  r.heights.assign(r.labels.size(), std::numeric_limits<float>::quiet_NaN());
  for (size_t i = 0; i < points.size(); ++i) AddToRaster(points[i], labels.size() == points.size() ? labels[i] : 0, &r);
  return r;
}

ImageRgb RasterImage(const ClassRaster& r) {
  ImageRgb img(std::max(1, r.width), std::max(1, r.height), Rgb8{0, 0, 0});
  for (int y = 0; y < r.height; ++y)
    for (int x = 0; x < r.width; ++x) {
      const size_t cell = static_cast<size_t>(y) * r.width + x;
      if (!std::isnan(r.heights[cell])) img(x, y) = ClassTable::Color(r.labels[cell]);
    }
  return img;
}

ClassRaster RasterizeTopDown(const TriangleMesh& mesh, double resolution) {
  GEOSEM_CHECK(std::isfinite(resolution) && resolution > 0, "--resolution must be > 0 metres, got ", resolution);
  ClassRaster r;
  r.resolution = resolution;
  if (mesh.vertices.empty()) return r;
  Eigen::Vector3f lo = mesh.vertices[0], hi = mesh.vertices[0];
  for (const auto& v : mesh.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  const double wd = std::floor((hi.x() - lo.x()) / resolution) + 1, ht = std::floor((hi.y() - lo.y()) / resolution) + 1;
  GEOSEM_CHECK(wd * ht <= 1e8, "--resolution ", resolution, " gives a raster of ", wd, "x", ht,
               " cells (the map spans ", hi.x() - lo.x(), " x ", hi.y() - lo.y(), " m); choose a coarser one");
  r.width = static_cast<int>(wd);
  r.height = static_cast<int>(ht);
  r.origin_x = lo.x();
  r.origin_y = lo.y();
  r.labels.assign(static_cast<size_t>(r.width) * r.height, 0);
  r.heights.assign(r.labels.size(), std::numeric_limits<float>::quiet_NaN());
  for (size_t i = 0; i < mesh.num_vertices(); ++i)
    AddToRaster(mesh.vertices[i], mesh.vertex_labels.empty() ? 0 : mesh.vertex_labels[i], &r);
  return r;
}

void SurfaceSites(const TriangleMesh& mesh, uint8_t class_id, std::vector<Eigen::Vector3f>* sites,
                  std::vector<uint8_t>* labels) {
  sites->clear();
  labels->clear();
  const bool labelled = mesh.vertex_labels.size() == mesh.vertices.size();
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const uint8_t l = labelled ? mesh.vertex_labels[i] : 0;
    if (class_id == 0 || l == class_id) sites->push_back(mesh.vertices[i]), labels->push_back(l);
  }
}

const char* DistanceMethodName(DistanceMethod m) { return m == DistanceMethod::kEsdf ? "esdf" : "exact"; }

struct DistanceField::Impl {
  const TsdfMap* map = nullptr;
  // kExact
  std::vector<Eigen::Vector3f> all;
  std::vector<uint8_t> all_labels;
  std::unique_ptr<eval::PointIndex> all_index;
  std::map<uint8_t, std::vector<Eigen::Vector3f>> by_class;
  std::map<uint8_t, std::unique_ptr<eval::PointIndex>> class_index;
  // kEsdf: key 0 = any class
  std::map<uint8_t, std::unique_ptr<Esdf>> esdf;
};

DistanceField::DistanceField(const TsdfMap& map, const TriangleMesh& mesh, double max_distance,
                             const std::vector<uint8_t>& classes, DistanceMethod method, int esdf_connectivity)
    : impl_(std::make_unique<Impl>()), max_distance_(max_distance), method_(method) {
  GEOSEM_CHECK(std::isfinite(max_distance) && max_distance > 0, "--max-distance must be > 0 metres, got ", max_distance);
  impl_->map = &map;
  std::vector<uint8_t> labels = mesh.vertex_labels;
  if (labels.size() != mesh.vertices.size()) labels.assign(mesh.vertices.size(), 0);
  if (method == DistanceMethod::kExact) {
    impl_->all = mesh.vertices;
    impl_->all_labels = labels;
    impl_->all_index = std::make_unique<eval::PointIndex>(impl_->all);
    for (size_t i = 0; i < impl_->all.size(); ++i) impl_->by_class[impl_->all_labels[i]].push_back(impl_->all[i]);
    for (auto& [id, pts] : impl_->by_class) impl_->class_index[id] = std::make_unique<eval::PointIndex>(pts);
    return;
  }
  std::vector<uint8_t> ids = {0};
  for (const uint8_t c : classes)
    if (c != 0 && std::find(ids.begin(), ids.end(), c) == ids.end()) ids.push_back(c);
  std::vector<std::unique_ptr<Esdf>> fields(ids.size());
  tbb::parallel_for(size_t{0}, ids.size(), [&](size_t k) {
    std::vector<Eigen::Vector3f> sites;
    std::vector<uint8_t> site_labels;
    SurfaceSites(mesh, ids[k], &sites, &site_labels);
    fields[k] = std::make_unique<Esdf>(std::move(sites), std::move(site_labels), map.voxel_size(), max_distance,
                                       esdf_connectivity);
  });
  for (size_t k = 0; k < ids.size(); ++k) impl_->esdf[ids[k]] = std::move(fields[k]);
}

DistanceField::~DistanceField() = default;

const Esdf* DistanceField::esdf(uint8_t class_id) const {
  const auto it = impl_->esdf.find(class_id);
  return it == impl_->esdf.end() ? nullptr : it->second.get();
}

namespace {
float Signed(const TsdfMap& map, const Eigen::Vector3d& p, float d) {
  float sdf = 0;
  if (map.DistanceAt(map.VoxelOf(p), &sdf) && sdf < 0) return -d;
  return d;
}
}  // namespace

DistanceField::Result DistanceField::Nearest(const Eigen::Vector3d& p) const {
  Result r;
  r.distance = static_cast<float>(max_distance_);
  if (!p.allFinite()) return r;
  if (method_ == DistanceMethod::kEsdf) {
    const Esdf::Result e = impl_->esdf.at(0)->Nearest(p);
    if (!e.known) return r;
    r.known = true;
    r.nearest_class = e.nearest_class;
    r.distance = Signed(*impl_->map, p, e.distance);
    return r;
  }
  if (impl_->all.empty()) return r;
  const eval::Neighbor n = impl_->all_index->Nearest(p.cast<float>());
  if (n.index < 0 || n.distance > max_distance_) return r;
  r.known = true;
  r.nearest_class = impl_->all_labels[static_cast<size_t>(n.index)];
  r.distance = Signed(*impl_->map, p, n.distance);
  return r;
}

DistanceField::Result DistanceField::NearestOfClass(const Eigen::Vector3d& p, uint8_t class_id) const {
  Result r;
  r.distance = static_cast<float>(max_distance_);
  if (method_ == DistanceMethod::kEsdf) {
    const Esdf* f = esdf(class_id);
    GEOSEM_CHECK(f != nullptr && class_id != 0, "no distance field was built for class id ", int(class_id));
    if (!p.allFinite()) return r;
    const Esdf::Result e = f->Nearest(p);
    if (!e.known) return r;
    r.known = true;
    r.nearest_class = class_id;
    r.distance = Signed(*impl_->map, p, e.distance);
    return r;
  }
  const auto it = impl_->class_index.find(class_id);
  if (!p.allFinite() || it == impl_->class_index.end()) return r;
  const eval::Neighbor n = it->second->Nearest(p.cast<float>());
  if (n.index < 0 || n.distance > max_distance_) return r;
  r.known = true;
  r.nearest_class = class_id;
  r.distance = Signed(*impl_->map, p, n.distance);
  return r;
}

std::vector<Eigen::Vector3d> ReadQueryPoints(const std::string& path) {
  std::vector<Eigen::Vector3d> pts;
  {
    std::ifstream in(path);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.find_first_not_of(" \t") == std::string::npos) continue;
      double v[3];
      int k = 0;
      bool ok = true;
      std::stringstream ss(line);
      std::string tok;
      while (std::getline(ss, tok, ',')) {
        size_t pos = 0;
        try {
          if (k < 3) v[k] = std::stod(tok, &pos);
        } catch (const std::exception&) {
          ok = false;
        }
        ok = ok && k < 3 && tok.find_first_not_of(" \t", pos) == std::string::npos && std::isfinite(v[k]);
        ++k;
      }
      ok = ok && k == 3;
      if (!ok && n == 1 && pts.empty()) continue;  // header
      GEOSEM_CHECK(ok, path, ":", n, ": expected three finite numbers x,y,z, got '", line, "'");
      pts.emplace_back(v[0], v[1], v[2]);
    }
  }
  GEOSEM_CHECK(!pts.empty(), path, ": no query points");
  return pts;
}

}  // namespace geosem::maptools
