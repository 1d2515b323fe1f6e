// synth/: procedural 3DRMS-style gardens, a pentagonal stereo rig, a ray-cast renderer, and a
// writer of the exact 3DRMS 2018 dataset layout (io/rdms.h).
//
// Entry point used by the CLI, the tests and the benchmarks of other modules:
//   synth::SynthOptions o; o.scene = 1; o.env = "clear"; o.frames = 3;
//   synth::WriteSyntheticDataset("/tmp/data", o);   // /tmp/data/clear_0001/..., model_10mm_0001.ply
//   auto seq = io::Sequence::Open("/tmp/data/clear_0001");
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geosem/io/rdms.h"

namespace geosem::synth {

struct SynthOptions {
  int scene = 1;                 // scene number: fully determines the garden (0..9999)
  std::string env = "clear";     // lighting preset: clear, cloudy, overcast, sunset, twilight
  int frames = 10;               // rig positions; each writes one image per camera
  int first_frame = 1;           // frame number of the first rig position
  int width = 640;               // image size
  int height = 480;
  double hfov_deg = 70.0;        // horizontal field of view
  double baseline_m = 0.03;      // stereo baseline of each pair
  double camera_height_m = 0.6;  // camera height above the ground
  double gt_spacing_m = 0.01;    // GT point cloud spacing (model_10mm_<scene>.ply)
  bool write_gt_model = true;    // write model_10mm_<scene>.ply
  bool show_progress = true;     // progress line on stderr
  int threads = 0;               // 0 = all cores
  double frame_step_m = 0.25;    // distance driven between rig positions (along the route)
  double tilt_deg = 5.0;         // cameras look this much below the horizon
  double rig_radius_m = 0.1;     // pentagon face centre from the rig axis
  int ao_samples = 2;            // ambient-occlusion rays per pixel (0 = off)
  bool sensor_noise = true;      // add sensor noise (off: clean renders, e.g. for tests)
  float blur = 0.35f;            // weight of the slight 3x3 blur (0..1)
  std::string style = "default"; // camera / domain style of the RGB (style.h): default | real2017

  void Check() const;  // throws geosem::Error naming the bad field
  std::string SceneName() const;     // "0001"
  std::string SequenceName() const;  // "clear_0001"
};

// Writes <out_root>/<env>_<scene>/vcam_k/... for k = 0..9 and <out_root>/model_10mm_<scene>.ply.
// Same options -> byte-identical files. Throws geosem::Error if out_root cannot be written.
void WriteSyntheticDataset(const std::string& out_root, const SynthOptions& options);

// Renders views in memory, without writing files: for each rig position (options.frames of
// them, numbered from options.first_frame) the cameras in `cams` (empty = all ten). Each View
// has rgb, camera, cam_from_world, GT labels and GT depth. Deterministic like the writer: a
// view equals what WriteSyntheticDataset writes for the same options.
std::vector<View> RenderSyntheticViews(const SynthOptions& options, const std::vector<int>& cams = {});

// The sensor-noise seed of one image (a hash of scene, camera and frame).
uint64_t NoiseSeed(int scene, int cam, int frame);


}  // namespace geosem::synth
