// Plain geometry containers shared by io/, mesh/, eval/ and synth/.
//
// Per-element attributes are optional: an empty vector means "absent"; a non-empty one has one
// entry per point / vertex / face.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "geosem/core/image.h"

namespace geosem {

struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb8> colors;      // optional
  std::vector<uint8_t> labels;   // optional, ClassTable ids
  std::vector<Eigen::Vector3f> normals;  // optional
  std::vector<float> scalars;    // optional, e.g. an error value for heat maps

  size_t size() const { return points.size(); }
};

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> faces;          // vertex indices, counter-clockwise seen from outside
  std::vector<Rgb8> vertex_colors;             // optional
  std::vector<uint8_t> vertex_labels;          // optional, ClassTable ids
  std::vector<Rgb8> face_colors;               // optional
  std::vector<uint8_t> face_labels;            // optional, ClassTable ids
  // optional: how much evidence a vertex rests on, the fused TSDF weight (observations, each
  // weighted by its uncertainty when fusion was; mesher.h) interpolated at the vertex. Written
  // to PLY as the float vertex property `confidence`.
  std::vector<float> vertex_confidence;

  size_t num_vertices() const { return vertices.size(); }
  size_t num_faces() const { return faces.size(); }
};

}  // namespace geosem
