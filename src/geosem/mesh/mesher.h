// Labelled marching cubes on a TsdfMap, incremental over dirty blocks, with welded vertices.
//
// Cells: the cell with lower corner at global voxel g joins the 8 voxel centres g + {0,1}^3; the
// cells of block b are those with g in block b, so cells on a block's upper faces read voxels of
// up to 7 neighbour blocks (+x, +y, +z and their combinations). A cell is meshed when all its
// 8 voxels are observed with weight >= min_weight.
// Vertices lie on voxel-lattice edges and are identified by (lower voxel, axis): the same edge
// seen from two cells or two blocks yields the same vertex, computed from the same two voxels
// with the same arithmetic, and Assemble() welds them (one vertex per edge; no duplicates
// across block boundaries). The crossing is linear: t = d0 / (d0 - d1), clamped to
// [0.001, 0.999] so two edges never give one position.
// Labels: a vertex takes the argmax of the two edge voxels' stored class scores interpolated
// with the same t (scores of a voxel without class evidence are left out; 0 = Unknown if
// neither has any). A face takes the majority of its vertices' labels; when all three differ,
// the label of its vertex with the largest interpolated score wins.
// Incremental: Update() re-meshes the blocks the integrator marked dirty and the 7 blocks below
// them whose cells read their voxels, then clears the dirty flags; Assemble() concatenates
// the per-block meshes in block-key order (deterministic).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "geosem/core/geometry.h"
#include "geosem/map/tsdf_map.h"

namespace geosem {

struct MeshOptions {
  // Voxels with a TSDF weight below this many observations count as unobserved (0: any
  // observed voxel, weight > 0).
  double min_weight = 0.0;
  // A sign change between voxels whose distances differ by more than this many voxels is not a
  // surface (it is the boundary between a +truncation free-space voxel and a -truncation voxel
  // behind an occluding edge); 0 disables the test (default: projective distances at grazing
  // angles legitimately jump by several voxels, so the test also removes real ground).
  double max_crossing_jump = 0.0;
  // Worker threads; 0 = all cores.
  int threads = 0;

  void Check() const;  // throws geosem::Error naming the bad field
};

// The mesh of one block's cells: local vertices (with their global edge keys) and faces.
struct BlockMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<uint64_t> edge_keys;
  std::vector<uint8_t> labels;   // class id per vertex (0 = Unknown)
  std::vector<float> confidence;  // interpolated stored score of the label (for face ties)
  std::vector<float> weight;      // interpolated TSDF weight (observations): TriangleMesh::vertex_confidence
  std::vector<Eigen::Vector3i> faces;
};

class IncrementalMesher {
 public:
  explicit IncrementalMesher(const MeshOptions& options = {});

  // Re-meshes dirty blocks and their lower neighbours, drops meshes of blocks that no longer
  // exist, clears the map's dirty flags. Returns the number of blocks meshed.
  size_t Update(TsdfMap* map);
  // Re-meshes every block of the map (dirty flags untouched).
  size_t UpdateAll(const TsdfMap& map);
  // The welded mesh: vertices, faces, vertex/face labels and class colours.
  TriangleMesh Assemble() const;

  size_t num_block_meshes() const { return meshes_.size(); }
  // Triangles the last Update / UpdateAll produced (the work of marching cubes it did).
  size_t last_update_faces() const { return last_update_faces_; }
  void Clear() { meshes_.clear(); }

 private:
  void MeshBlocks(const TsdfMap& map, const std::vector<int32_t>& slots);
  MeshOptions options_;
  std::unordered_map<uint64_t, BlockMesh> meshes_;
  // What the map looked like at the last Update: blocks are looked for among the cached meshes
  // only when the map may have removed some (TsdfMap::removal_generation), so an Update costs
  // what changed, not the size of the map.
  uint64_t seen_generation_ = ~uint64_t{0};
  int32_t seen_blocks_ = 0;
  size_t last_update_faces_ = 0;
};

// Meshes one block's cells (exposed for tests and benchmarks).
BlockMesh MeshBlock(const TsdfMap& map, int32_t slot, const MeshOptions& options);

// One-shot: the welded labelled mesh of the whole map.
TriangleMesh ExtractMesh(const TsdfMap& map, const MeshOptions& options = {});

// Edge key of the lattice edge from global voxel v along axis (0 x, 1 y, 2 z); 20 bits per axis.
inline uint64_t PackEdgeKey(const Eigen::Vector3i& v, int axis) {
  constexpr int64_t off = int64_t{1} << 19;
  constexpr uint64_t m = (uint64_t{1} << 20) - 1;
  return (((static_cast<uint64_t>(v.x() + off) & m) | ((static_cast<uint64_t>(v.y() + off) & m) << 20) |
           ((static_cast<uint64_t>(v.z() + off) & m) << 40))
          << 2) |
         static_cast<uint64_t>(axis);
}

// Writes the mesh as binary PLY with per-vertex class colours and a vertex `label` property
// (and per-face labels/colours), atomically.
void WriteLabelledMeshPly(const std::string& path, const TriangleMesh& mesh);

// The 3DRMS submission mesh: faces labelled 1..8 only (faces labelled 9 Background and 0
// Unknown are dropped), unreferenced vertices removed, per-face class colours, no vertex
// attributes.
TriangleMesh MakeSubmissionMesh(const TriangleMesh& mesh);
// Writes MakeSubmissionMesh(mesh) as ASCII PLY with per-face colour (red/green/blue uchar),
// atomically.
void WriteSubmissionPly(const std::string& path, const TriangleMesh& mesh);

}  // namespace geosem
