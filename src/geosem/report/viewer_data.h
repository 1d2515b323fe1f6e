// What the report's 3D viewer loads: the semantic mesh (decimated when large), its per-vertex
// error against GT and a subsample of the GT cloud with its error against the mesh, packed into
// one little-endian binary blob that travels base64-encoded inside a `.js` file (browsers refuse
// fetch() of file:// URLs, but load <script src> from disk).
//
//   ViewerMesh v = MakeViewerMesh(mesh, &rec_to_gt_cloud, &gt_to_mesh_cloud, opts);
//   std::string js = ViewerDataScript(0, v, meta);   // window.GEOSEM_RUNS[0] = {...}
//
// Blob layout (all little-endian, each array starts at a 4-byte aligned offset given in
// ViewerMesh::Layout): positions uint16 x 3 per vertex (quantised in the bounding box), face
// indices uint32 x 3, vertex labels uint8, face labels uint8, [vertex error uint8], [GT points
// uint16 x 3], [GT error uint8], then the level of detail drawn while the view moves, when there
// is one: [LOD positions uint16 x 3, LOD face indices uint32 x 3, LOD vertex labels, LOD face
// labels, LOD vertex error]. Errors are quantised: 0..254 = distance / scale_max_m * 254
// (clamped), 255 = unknown.
// Thread safety: reentrant.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geosem/core/geometry.h"

namespace geosem::report {

struct ViewerDataOptions {
  size_t max_faces = 300000;      // decimate (vertex clustering) above this many triangles
  size_t max_gt_points = 200000;  // GT heat-map points kept (uniform stride subsample)
  float scale_max_m = 0.10f;      // heat-map colour scale top (metres), as `eval mesh --heatmap-max`
  // Level of detail drawn while the user drags (software WebGL draws ~1.3 M triangles/s): a second
  // vertex-clustered copy with at most lod_faces triangles, made when the shown mesh has more than
  // 2 x lod_faces. 0: none.
  size_t lod_faces = 40000;
  void Check() const;
};

// Vertex-clustering decimation: vertices are merged per cell of a uniform grid whose cell size
// grows until at most `max_faces` triangles remain; degenerate and duplicate triangles are
// dropped; a cluster keeps the position mean and the label / colour of its first vertex. A mesh
// with at most `max_faces` faces is returned unchanged. Vertex and face attributes are carried.
TriangleMesh DecimateMesh(const TriangleMesh& mesh, size_t max_faces);

struct ViewerMesh {
  TriangleMesh mesh;                     // what the viewer shows (maybe decimated); vertex_labels set
  size_t full_vertices = 0, full_faces = 0;  // counts of the mesh as read (shown in the page)
  std::vector<float> vertex_error;       // reconstruction -> GT distance per shown vertex (empty: none)
  std::vector<Eigen::Vector3f> gt_points;  // GT heat-map subsample (empty: none)
  std::vector<float> gt_error;           // GT -> reconstruction distance per gt_points entry
  size_t full_gt_points = 0;             // GT heat-map points before subsampling
  float scale_max_m = 0.10f;
  TriangleMesh lod;                      // coarser copy drawn while the view moves (empty: none)
  std::vector<float> lod_vertex_error;   // as vertex_error, per lod vertex (empty when vertex_error is)
};

// Labels: vertex labels of `mesh` if present, else derived from face labels (first face that
// uses the vertex), else from class colours (eval/class_colors.h), else all Unknown.
// `mesh_to_gt` (a heat-map cloud: points + scalars) gives each vertex the error of its nearest
// heat-map point (the cloud holds the mesh's own vertices, so the match is exact up to
// decimation); `gt_to_mesh` is subsampled to max_gt_points. Either may be null. The LOD (see
// ViewerDataOptions::lod_faces) is decimated from the shown mesh and gets its errors the same way.
ViewerMesh MakeViewerMesh(TriangleMesh mesh, const PointCloud* mesh_to_gt, const PointCloud* gt_to_mesh,
                          const ViewerDataOptions& options);

// The binary blob described above, and where each array starts (bytes; -1 = absent).
struct BlobLayout {
  int64_t positions = -1, indices = -1, vertex_labels = -1, face_labels = -1, vertex_error = -1,
          gt_points = -1, gt_error = -1, lod_positions = -1, lod_indices = -1, lod_vertex_labels = -1,
          lod_face_labels = -1, lod_vertex_error = -1;
  Eigen::Vector3f box_min = Eigen::Vector3f::Zero(), box_max = Eigen::Vector3f::Zero();
  size_t bytes = 0;
};
std::vector<uint8_t> PackViewerBlob(const ViewerMesh& v, BlobLayout* layout);
// Inverse of PackViewerBlob (positions dequantised), for tests and tools.
ViewerMesh UnpackViewerBlob(const std::vector<uint8_t>& blob, const BlobLayout& layout, size_t num_vertices,
                            size_t num_faces, size_t num_gt_points, float scale_max_m, size_t num_lod_vertices = 0,
                            size_t num_lod_faces = 0);

uint8_t QuantiseError(float distance_m, float scale_max_m);
float DequantiseError(uint8_t q, float scale_max_m);  // NaN for 255

std::string Base64Encode(const uint8_t* data, size_t size);
std::vector<uint8_t> Base64Decode(const std::string& text);  // throws geosem::Error on bad input

// `window.GEOSEM_RUNS[index] = {meta..., layout..., blob: "<base64>"};` : the run's data file.
// `meta` (name, counts, legend) is merged into the object.
std::string ViewerDataScript(int index, const ViewerMesh& v, const nlohmann::json& meta);

// Standard PLY copies of what the viewer shows, for MeshLab / CloudCompare: the shown mesh with
// per-vertex heat colours (reconstruction -> GT) and class labels, and the GT subsample as a
// coloured cloud with a float `error` property. Written atomically; files are skipped (false)
// when the data is absent.
bool WriteHeatMeshPly(const std::string& path, const ViewerMesh& v);
bool WriteGtHeatCloudPly(const std::string& path, const ViewerMesh& v);

}  // namespace geosem::report
