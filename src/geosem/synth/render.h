// The garden renderer: Embree 3 ray casting with procedural textures, sun and sky lighting,
// cast shadows, ambient occlusion, haze, sensor noise and a slight blur.
//
// GT per pixel comes from the centre ray of the pixel: the class of the first surface hit, and
// its z-depth in metres (the distance along the camera's optical axis). Rays that hit nothing
// see the sky: label Background (9), depth 0 (= invalid). Background surfaces (the far ground,
// the tree line and buildings around the garden) carry their real depth.
//
// Determinism: every random number (AO directions, soft-shadow jitter, sensor noise) is a hash
// of the scene, the world position or the (camera, frame, pixel), never of the thread or the
// evaluation order, so the same inputs give byte-identical images with any thread count.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "geosem/core/camera.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"
#include "geosem/synth/garden.h"

namespace geosem::synth {

// A lighting preset. All colours are linear RGB.
struct Environment {
  std::string name;
  Eigen::Vector3f sun_direction{0, 0, 1};  // unit, towards the sun (world)
  Eigen::Vector3f sun_radiance{0, 0, 0};   // direct light (0 = no sun)
  float sun_jitter_rad = 0.01f;            // soft shadows: cone half angle of shadow-ray jitter
  Eigen::Vector3f sky_zenith{0.3f, 0.5f, 0.9f};
  Eigen::Vector3f sky_horizon{0.7f, 0.8f, 0.9f};
  Eigen::Vector3f ambient_up{0.5f, 0.6f, 0.8f};    // irradiance from the sky (normal up)
  Eigen::Vector3f ambient_down{0.2f, 0.2f, 0.15f}; // bounce light from the ground (normal down)
  float cloud_cover = 0.1f;       // 0 clear sky .. 1 overcast
  Eigen::Vector3f cloud_color{1, 1, 1};
  float haze_distance_m = 250;    // aerial perspective: fraction exp(-d / haze) of the surface remains
  float exposure = 1.0f;          // multiplies radiance before tone mapping
  float noise_sigma = 2.0f;       // sensor noise, standard deviation in 8-bit levels
  Eigen::Vector3f white_balance{1, 1, 1};
};

// The five presets: clear, cloudy, overcast, sunset, twilight. The sun azimuth depends on the
// scene number (deterministic); elevation and colours on the preset. Throws geosem::Error for
// an unknown name, listing the valid ones.
Environment MakeEnvironment(const std::string& name, int scene);

struct RenderOptions {
  int ao_samples = 2;         // ambient-occlusion rays per pixel (0 = off)
  float ao_radius_m = 0.6f;   // their length
  float blur = 0.35f;         // weight of the 3x3 blur mixed into each pixel (0 = none, 1 = full)
  bool sensor_noise = true;   // add the environment's sensor noise
  bool vignetting = true;     // darken the image corners slightly

  void Check() const;  // throws geosem::Error naming the bad field
};

struct RenderedView {
  ImageRgb rgb;
  LabelImage labels;  // ClassTable ids of the first hit (Background for the sky)
  DepthImage depth;   // z-depth in metres, 0 for the sky
};

// Owns the Embree device and scene of one garden. Build once, render many views.
class GardenRenderer {
 public:
  // Copies what it needs from `garden` (which may be destroyed afterwards). `threads` limits the
  // threads Embree uses to build its BVH (0 = all).
  explicit GardenRenderer(const Garden& garden, int threads = 0);
  ~GardenRenderer();
  GardenRenderer(const GardenRenderer&) = delete;
  GardenRenderer& operator=(const GardenRenderer&) = delete;

  // Renders one view. `noise_seed` seeds the sensor noise (use a hash of scene, camera, frame).
  // Thread safe; parallel over rows with TBB (run it inside RunWithThreadLimit of core/parallel.h to
  // limit threads).
  RenderedView Render(const PinholeCamera& camera, const Rigid3d& cam_from_world, const Environment& env,
                      uint64_t noise_seed, const RenderOptions& options = {}) const;

  // GT only (labels and depth of the centre rays, no shading): fast, for tests and checks.
  void RenderGt(const PinholeCamera& camera, const Rigid3d& cam_from_world, LabelImage* labels,
                DepthImage* depth) const;

  // The first hit along a ray (world frame): distance t along `dir` (same units as |dir|) and
  // the class, or t = +inf and Background when the ray sees the sky.
  void CastRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double* t, uint8_t* label) const;

  int scene() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Colourises a depth map for viewing: near = warm, far = cool (log scale between near_m and
// far_m), invalid (0) = black.
ImageRgb ColorizeDepth(const DepthImage& depth, float near_m = 0.3f, float far_m = 40.0f);

}  // namespace geosem::synth
