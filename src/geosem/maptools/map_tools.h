// What a saved map answers without re-running anything (geosem map info|mesh|merge|raster|query):
// its summary, its mesh at another evidence threshold or of some classes only, the fusion of two
// maps of one garden, a top-down class raster, and distances to the nearest surface of any class
// or of one class (a per-class distance field).
//
// Maps here are maps as fused, before the evidence filter (what geosem run / fuse save; see
// pipeline/map_file.h): every function that needs surfaces applies `min_weight` itself, on
// a copy, exactly as the pipeline's Finish does, so `MeshMap(map, w)` is the mesh `geosem run
// --min-weight w` wrote.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "geosem/core/geometry.h"
#include "geosem/core/image.h"
#include "geosem/map/tsdf_map.h"
#include "geosem/maptools/esdf.h"
#include "geosem/mesh/mesher.h"

namespace geosem::maptools {

struct MapSummary {
  size_t blocks = 0, voxels_allocated = 0, voxels_observed = 0;
  size_t memory_bytes = 0, bytes_per_voxel = 0;
  Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();  // observed voxel centres (m)
  std::vector<uint8_t> class_ids;
  std::vector<size_t> class_voxels;  // observed voxels whose fused class is class_ids[c]
  size_t voxels_without_class = 0;   // observed, no class evidence
  uint32_t voxel_data_crc32 = 0;     // CRC-32 of the serialised map without metadata (content identity)
};
MapSummary SummarizeMap(const TsdfMap& map);

// The labelled mesh of `map` after the evidence filter at `min_weight` (on a copy), with only the
// faces whose three vertices are of one of `classes` (empty: all), vertices re-indexed.
TriangleMesh MeshMap(const TsdfMap& map, double min_weight, const MeshOptions& options = {},
                     const std::vector<uint8_t>& classes = {});

// Fuses `other` into `into` as integration would have (both maps as fused, same voxel size,
// classes and semantic fusion, else geosem::Error naming `what`): per voxel the weighted mean of
// the distances, weights added and capped at `max_weight` observations, class scores combined by
// their semantic weights (average fusion) or log-probabilities added (Bayesian fusion).
void MergeInto(TsdfMap* into, const TsdfMap& other, double max_weight, const std::string& what);

// A top-down class map: per cell of `resolution` metres, the class of the highest mesh vertex.
struct ClassRaster {
  int width = 0, height = 0;
  double resolution = 0.05;
  double origin_x = 0, origin_y = 0;  // world x, y of the lower-left corner of cell (0, height-1)
  std::vector<uint8_t> labels;        // row-major, row 0 = north (largest y); 0 = empty
  std::vector<float> heights;         // z of that vertex (NaN: empty)
};
ClassRaster RasterizeTopDown(const TriangleMesh& mesh, double resolution);
// The same for labelled points (e.g. the GT cloud) on the grid of `grid` (its size, origin and
// resolution): points outside it are left out, so both rasters line up cell for cell.
ClassRaster RasterizeOnGrid(const std::vector<Eigen::Vector3f>& points, const std::vector<uint8_t>& labels,
                            const ClassRaster& grid);
// The raster as an image: class colours, black where there is no surface.
ImageRgb RasterImage(const ClassRaster& raster);

// Distances to the surfaces of a mesh extracted from the map: to any surface, and per class.
// Sites are the mesh's vertices (they lie on the zero crossing, at most 0.87 voxel apart on a
// surface). Two ways to find the nearest:
//   kEsdf   the Euclidean distance field on the map's voxel grid (esdf.h), one for any class and
//           one per class in `classes`, built once; within one voxel of the exact distance for
//           >= 99 % of query points (MapTools tests), usually equal to it.
//   kExact  a k-d tree per class over the vertices: the exact distance to the nearest vertex
//           (the reference the ESDF is checked against; every class is available).
// The distance is signed by the map's TSDF where the query voxel is observed (negative behind a
// surface) and capped at `max_distance`: beyond it, or with no surface of that class, it is
// max_distance and `known` is false.
enum class DistanceMethod { kEsdf, kExact };

// The distance fields' sites: the mesh's vertices with their labels (0 without labels), all of
// them (class_id 0) or those of one class.
void SurfaceSites(const TriangleMesh& mesh, uint8_t class_id, std::vector<Eigen::Vector3f>* sites,
                  std::vector<uint8_t>* labels);
const char* DistanceMethodName(DistanceMethod m);

class DistanceField {
 public:
  DistanceField(const TsdfMap& map, const TriangleMesh& mesh, double max_distance,
                const std::vector<uint8_t>& classes = {}, DistanceMethod method = DistanceMethod::kEsdf,
                int esdf_connectivity = 26);
  ~DistanceField();
  struct Result {
    float distance = 0;        // metres, signed (see above)
    uint8_t nearest_class = 0;  // class id of the nearest surface vertex (0: unknown)
    bool known = false;
  };
  Result Nearest(const Eigen::Vector3d& p) const;
  // kEsdf: `class_id` must be one of the constructor's `classes` (geosem::Error otherwise).
  Result NearestOfClass(const Eigen::Vector3d& p, uint8_t class_id) const;
  double max_distance() const { return max_distance_; }
  DistanceMethod method() const { return method_; }
  // kEsdf: the field of one class (0: any class), or nullptr.
  const Esdf* esdf(uint8_t class_id) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double max_distance_;
  DistanceMethod method_;
};

// Query points of a CSV file (geosem map query --points): x,y,z per line, metres; a first line
// that is not three numbers is a header, blank lines are skipped. geosem::Error naming the file
// and line for anything else, or when there is no point.
std::vector<Eigen::Vector3d> ReadQueryPoints(const std::string& path);

}  // namespace geosem::maptools
