#include "geosem/mesh/mesher.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/parallel.h"
#include "geosem/io/ply.h"
#include "geosem/mesh/marching_cubes.h"

namespace geosem {

void MeshOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(min_weight) && min_weight >= 0, "--min-weight (MeshOptions.min_weight) must be >= 0 observations, got ",
               min_weight);
  GEOSEM_CHECK(std::isfinite(max_crossing_jump) && max_crossing_jump >= 0,
               "--max-jump (MeshOptions.max_crossing_jump) must be >= 0 voxels (0 = off), got ", max_crossing_jump);
  GEOSEM_CHECK(threads >= 0, "--threads (MeshOptions.threads) must be >= 0 (0 = all cores), got ", threads);
}

namespace {
constexpr int kExt = 9;  // 8 voxels + 1 from the upper neighbours
constexpr int kExtVoxels = kExt * kExt * kExt;

inline int ExtIndex(int x, int y, int z) { return x + kExt * (y + kExt * z); }

struct Gathered {
  float dist[kExtVoxels];     // in voxels
  bool valid[kExtVoxels];
  int32_t slot[kExtVoxels];
  int16_t index[kExtVoxels];
};
}  // namespace

BlockMesh MeshBlock(const TsdfMap& map, int32_t slot, const MeshOptions& options) {
  BlockMesh out;
  const McTable& table = MarchingCubesTable();
  const Eigen::Vector3i b = map.block_index(slot);
  const uint16_t min_w = static_cast<uint16_t>(
      std::max(1.0, std::min(65535.0, std::ceil(options.min_weight * TsdfMap::kWeightUnits - 1e-9))));
  // Neighbour slots: nb[dx + 2 dy + 4 dz].
  int32_t nb[8];
  for (int n = 0; n < 8; ++n)
    nb[n] = n == 0 ? slot : map.FindBlock(b + Eigen::Vector3i(n & 1, (n >> 1) & 1, (n >> 2) & 1));
  thread_local Gathered g;
  const float to_vox = 1.0f / TsdfMap::kDistanceUnitsPerVoxel;
  bool any_neg = false, any_pos = false;
  for (int z = 0; z < kExt; ++z)
    for (int y = 0; y < kExt; ++y)
      for (int x = 0; x < kExt; ++x) {
        const int e = ExtIndex(x, y, z);
        const int n = (x >> 3) | ((y >> 3) << 1) | ((z >> 3) << 2);
        const int32_t s = nb[n];
        if (s < 0) {
          g.valid[e] = false;
          continue;
        }
        const int vi = (x & 7) + 8 * (y & 7) + 64 * (z & 7);
        const uint16_t w = map.weight(s)[vi];
        g.valid[e] = w >= min_w;
        g.dist[e] = map.distance(s)[vi] * to_vox;
        g.slot[e] = s;
        g.index[e] = static_cast<int16_t>(vi);
        if (g.valid[e]) {
          any_neg |= g.dist[e] < 0;
          any_pos |= g.dist[e] >= 0;
        }
      }
  if (!any_neg || !any_pos) return out;

  int edge_vertex[kExtVoxels * 3];
  std::fill(edge_vertex, edge_vertex + kExtVoxels * 3, -1);
  const int C = map.num_classes();
  const float vs = static_cast<float>(map.voxel_size());
  const Eigen::Vector3i origin = b * 8;
  const float jump = static_cast<float>(options.max_crossing_jump);
  std::vector<float> sc(std::max(C, 1));
  auto make_vertex = [&](int ea, int axis, int lx, int ly, int lz) -> int {
    int& slot_v = edge_vertex[ea * 3 + axis];
    if (slot_v >= 0) return slot_v;
    const int eb = ea + (axis == 0 ? 1 : axis == 1 ? kExt : kExt * kExt);
    const float d0 = g.dist[ea], d1 = g.dist[eb];
    float t = d0 / (d0 - d1);
    t = std::min(0.999f, std::max(0.001f, t));
    Eigen::Vector3f p(static_cast<float>(origin.x() + lx), static_cast<float>(origin.y() + ly),
                      static_cast<float>(origin.z() + lz));
    p[axis] += t;
    uint8_t label = 0;
    float conf = 0;
    if (C > 0) {
      const bool h0 = map.sem_weight(g.slot[ea])[g.index[ea]] > 0, h1 = map.sem_weight(g.slot[eb])[g.index[eb]] > 0;
      if (h0 || h1) {
        const uint16_t* s0 = map.scores(g.slot[ea]) + static_cast<size_t>(g.index[ea]) * C;
        const uint16_t* s1 = map.scores(g.slot[eb]) + static_cast<size_t>(g.index[eb]) * C;
        const float w0 = h0 && h1 ? 1 - t : (h0 ? 1.0f : 0.0f), w1 = h0 && h1 ? t : (h1 ? 1.0f : 0.0f);
        int best = 0;
        for (int c = 0; c < C; ++c) {
          sc[c] = w0 * s0[c] + w1 * s1[c];
          if (sc[c] > sc[best]) best = c;
        }
        label = map.class_ids()[best];
        conf = sc[best];
      }
    }
    slot_v = static_cast<int>(out.vertices.size());
    out.vertices.push_back(p * vs);
    Eigen::Vector3i gv = origin + Eigen::Vector3i(lx, ly, lz);
    out.edge_keys.push_back(PackEdgeKey(gv, axis));
    out.labels.push_back(label);
    out.confidence.push_back(conf);
    {
      const float wa = TsdfMap::WeightObservations(map.weight(g.slot[ea])[g.index[ea]]);
      const float wb = TsdfMap::WeightObservations(map.weight(g.slot[eb])[g.index[eb]]);
      out.weight.push_back((1 - t) * wa + t * wb);
    }
    return slot_v;
  };

  for (int z = 0; z < 8; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) {
        int corner_e[8];
        int config = 0;
        bool ok = true;
        for (int c = 0; c < 8 && ok; ++c) {
          const int e = ExtIndex(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1));
          ok = g.valid[e];
          corner_e[c] = e;
          if (g.dist[e] < 0) config |= 1 << c;
        }
        if (!ok || config == 0 || config == 255) continue;
        const auto& tris = table.triangles[config];
        if (jump > 0) {
          bool spurious = false;
          for (int e = 0; e < 12 && !spurious; ++e) {
            const float da = g.dist[corner_e[table.edge_corners[e][0]]], db = g.dist[corner_e[table.edge_corners[e][1]]];
            if ((da < 0) != (db < 0) && std::abs(da - db) > jump) spurious = true;
          }
          if (spurious) continue;
        }
        for (const auto& tri : tris) {
          Eigen::Vector3i f;
          for (int k = 0; k < 3; ++k) {
            const int e = tri[k];
            const int a = table.edge_corners[e][0];
            const int lx = x + (a & 1), ly = y + ((a >> 1) & 1), lz = z + ((a >> 2) & 1);
            f[k] = make_vertex(corner_e[a], table.edge_axis[e], lx, ly, lz);
          }
          out.faces.push_back(f);
        }
      }
  return out;
}

IncrementalMesher::IncrementalMesher(const MeshOptions& options) : options_(options) { options_.Check(); }

void IncrementalMesher::MeshBlocks(const TsdfMap& map, const std::vector<int32_t>& slots) {
  std::vector<BlockMesh> results(slots.size());
  ParallelFor(slots.size(), options_.threads, 4, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) results[i] = MeshBlock(map, slots[i], options_);
  });
  last_update_faces_ = 0;
  for (size_t i = 0; i < slots.size(); ++i) {
    const uint64_t key = map.block_key(slots[i]);
    last_update_faces_ += results[i].faces.size();
    if (results[i].faces.empty()) meshes_.erase(key);
    else meshes_[key] = std::move(results[i]);
  }
}

size_t IncrementalMesher::Update(TsdfMap* map) {
  GEOSEM_CHECK(map != nullptr, "IncrementalMesher::Update: map is null");
  std::vector<Eigen::Vector3i> seeds;
  for (int32_t s : map->DirtyBlocks()) seeds.push_back(map->block_index(s));
  // Meshes of blocks that were removed from the map: drop them, re-mesh their neighbours. Only
  // after something may have removed blocks; otherwise every cached mesh's block still exists.
  if (map->removal_generation() != seen_generation_ || map->num_blocks() < seen_blocks_ ||
      meshes_.size() > static_cast<size_t>(map->num_blocks())) {
    for (auto it = meshes_.begin(); it != meshes_.end();) {
      if (map->FindBlock(it->first) < 0) {
        seeds.push_back(UnpackBlockKey(it->first));
        it = meshes_.erase(it);
      } else {
        ++it;
      }
    }
  }
  std::unordered_set<int32_t> pending;
  for (const Eigen::Vector3i& b : seeds)
    for (int n = 0; n < 8; ++n) {
      const int32_t s = map->FindBlock(b - Eigen::Vector3i(n & 1, (n >> 1) & 1, (n >> 2) & 1));
      if (s >= 0) pending.insert(s);
    }
  std::vector<int32_t> slots(pending.begin(), pending.end());
  std::sort(slots.begin(), slots.end());
  MeshBlocks(*map, slots);
  map->ClearDirty();
  seen_generation_ = map->removal_generation();
  seen_blocks_ = map->num_blocks();
  return slots.size();
}

size_t IncrementalMesher::UpdateAll(const TsdfMap& map) {
  meshes_.clear();
  std::vector<int32_t> slots(map.num_blocks());
  for (int32_t s = 0; s < map.num_blocks(); ++s) slots[s] = s;
  MeshBlocks(map, slots);
  return slots.size();
}

TriangleMesh IncrementalMesher::Assemble() const {
  std::vector<uint64_t> keys;
  keys.reserve(meshes_.size());
  size_t nv = 0, nf = 0;
  for (const auto& [k, m] : meshes_) {
    keys.push_back(k);
    nv += m.vertices.size();
    nf += m.faces.size();
  }
  std::sort(keys.begin(), keys.end());
  TriangleMesh out;
  out.vertices.reserve(nv);
  out.vertex_labels.reserve(nv);
  out.vertex_confidence.reserve(nv);
  out.faces.reserve(nf);
  std::vector<float> conf;
  conf.reserve(nv);
  BlockHashTable weld(nv);
  std::vector<int> local;
  for (uint64_t k : keys) {
    const BlockMesh& m = meshes_.at(k);
    local.resize(m.vertices.size());
    for (size_t i = 0; i < m.vertices.size(); ++i) {
      auto [id, inserted] = weld.Insert(m.edge_keys[i], static_cast<int32_t>(out.vertices.size()));
      if (inserted) {
        out.vertices.push_back(m.vertices[i]);
        out.vertex_labels.push_back(m.labels[i]);
        conf.push_back(m.confidence[i]);
        out.vertex_confidence.push_back(m.weight[i]);
      }
      local[i] = id;
    }
    for (const Eigen::Vector3i& f : m.faces) out.faces.emplace_back(local[f[0]], local[f[1]], local[f[2]]);
  }
  out.vertex_colors.resize(out.vertices.size());
  for (size_t i = 0; i < out.vertices.size(); ++i) out.vertex_colors[i] = ClassTable::Color(out.vertex_labels[i]);
  out.face_labels.resize(out.faces.size());
  out.face_colors.resize(out.faces.size());
  for (size_t f = 0; f < out.faces.size(); ++f) {
    const auto& F = out.faces[f];
    const uint8_t a = out.vertex_labels[F[0]], b = out.vertex_labels[F[1]], c = out.vertex_labels[F[2]];
    uint8_t l;
    if (a == b || a == c) l = a;
    else if (b == c) l = b;
    else {
      int best = 0;
      for (int k = 1; k < 3; ++k)
        if (conf[F[k]] > conf[F[best]]) best = k;
      l = out.vertex_labels[F[best]];
    }
    out.face_labels[f] = l;
    out.face_colors[f] = ClassTable::Color(l);
  }
  return out;
}

TriangleMesh ExtractMesh(const TsdfMap& map, const MeshOptions& options) {
  IncrementalMesher mesher(options);
  mesher.UpdateAll(map);
  return mesher.Assemble();
}

void WriteLabelledMeshPly(const std::string& path, const TriangleMesh& mesh) {
  io::PlyWriteOptions o;
  o.format = io::PlyFormat::kBinaryLittleEndian;
  o.label_property = "label";
  io::WritePlyMesh(path, mesh, o);
}

TriangleMesh MakeSubmissionMesh(const TriangleMesh& mesh) {
  GEOSEM_CHECK(mesh.face_labels.size() == mesh.faces.size(), "submission mesh: faces have no labels (",
               mesh.face_labels.size(), " labels for ", mesh.faces.size(), " faces)");
  TriangleMesh out;
  std::vector<int> remap(mesh.vertices.size(), -1);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const uint8_t l = mesh.face_labels[f];
    if (l < ClassTable::kGrass || l > ClassTable::kTree) continue;
    Eigen::Vector3i nf;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[mesh.faces[f][k]];
      if (r < 0) {
        r = static_cast<int>(out.vertices.size());
        out.vertices.push_back(mesh.vertices[mesh.faces[f][k]]);
      }
      nf[k] = r;
    }
    out.faces.push_back(nf);
    out.face_colors.push_back(ClassTable::Color(l));
  }
  return out;
}

void WriteSubmissionPly(const std::string& path, const TriangleMesh& mesh) {
  io::PlyWriteOptions o;
  o.format = io::PlyFormat::kAscii;
  io::WritePlyMesh(path, MakeSubmissionMesh(mesh), o);
}

}  // namespace geosem
