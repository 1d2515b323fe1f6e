// Analytic scenes with exact geometry and labels (planes, spheres, axis-aligned boxes): ray-cast
// depth and label maps, and the exact signed distance, for tests and benchmarks of fusion.
// Test support (library geosem::testing_scenes, built with the tests or the benchmarks): no
// module library and not the geosem app link it.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "geosem/core/camera.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"

namespace geosem {

class AnalyticScene {
 public:
  // Plane n . x = offset (n normalised); the solid side is n . x < offset.
  void AddPlane(const Eigen::Vector3d& normal, double offset, uint8_t label);
  void AddSphere(const Eigen::Vector3d& centre, double radius, uint8_t label);
  void AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, uint8_t label);

  // Ray cast from the camera: z-depth (0 where nothing is hit within max_depth) and labels
  // (0 = nothing hit). Pixel centres at integer coordinates (core/camera.h).
  void Render(const PinholeCamera& camera, const Rigid3d& cam_from_world, double max_depth, DepthImage* depth,
              LabelImage* labels = nullptr) const;

  // Signed distance to the union of the primitives (negative inside), and the label of the
  // nearest primitive.
  double SignedDistance(const Eigen::Vector3d& p, uint8_t* label = nullptr) const;

  // A garden-like scene: ground plane z = 0 (Grass / Pavement strips), hedges (boxes), topiary
  // and rose bushes (spheres), an obstacle box and tree crowns (spheres), spread over about
  // 16 x 16 m around the origin. Deterministic for a seed.
  static AnalyticScene Garden(unsigned seed = 1);

 private:
  struct Prim {
    int type;  // 0 plane, 1 sphere, 2 box
    Eigen::Vector3d a, b;
    double r;
    uint8_t label;
  };
  std::vector<Prim> prims_;
};

// Soft class probabilities from a label image: the label's channel gets `confidence`, the others
// share the rest; pixels with label 0 or a label not in `class_ids` get a uniform distribution.
ClassScores SoftScoresFromLabels(const LabelImage& labels, const std::vector<uint8_t>& class_ids, float confidence);

}  // namespace geosem
