// Projective semantic TSDF integration into a TsdfMap (map/tsdf_map.h).
//
// One call integrates one depth map (z-depth, metres) seen by a pinhole camera at cam_from_world,
// optionally with per-pixel class probabilities (ClassScores, HxWxC, channel c <-> the map's
// class_ids()[c]) or hard labels (LabelImage of ClassTable ids; one-hot).
//
// Algorithm (docs/fusion.md):
//  1. Pixels: a depth is used if it is finite and within [min_range, max_range]; non-finite
//     depths are counted (IntegrateStats::pixels_nonfinite) and never fused.
//  2. Block allocation: for every used pixel (every alloc_stride-th in x and y) the ray segment of z-depths [d - trunc, d + trunc]
//     is walked block by block (3D DDA); keys are deduplicated per thread, merged, and new blocks
//     allocated in ascending key order. The blocks touched by the segments are this frame's
//     blocks.
//  3. Update, parallel over the touched blocks (TBB; each voxel is written by one task, no
//     locks): each voxel centre is projected to its nearest pixel; with d that pixel's depth and
//     z the voxel's depth, sdf = d - z (projective distance along the optical axis). Voxels with
//     sdf < -trunc are not touched; otherwise tsdf = min(sdf, trunc) is averaged in with weight w
//     (constant 1, or min(1, (ref / d)^2)), the weight is capped at max_weight. Voxels with
//     |sdf| < trunc also fuse the pixel's class probabilities with the same w: running average
//     (SemanticFusion::kAverage) or Bayesian log-probability sum (kBayesian). Results are
//     bit-identical for any thread count: the per-voxel arithmetic does not depend on the split.
//  4. Touched blocks are marked dirty for the mesher.
// The evidence filter (FilterLowWeightVoxels, map/tsdf_map.h) runs after integration.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "geosem/core/camera.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"
#include "geosem/map/tsdf_map.h"

namespace geosem {

enum class DepthWeighting {
  kConstant = 0,       // w = 1 per observation
  kInverseSquare = 1,  // w = min(1, (weight_ref_depth / d)^2): far, noisier depths count less
};

struct IntegratorOptions {
  // Depths outside [min_range, max_range] (metres) are ignored. Paper: 0.5 to 5-10 m.
  double min_range = 0.5;
  double max_range = 5.0;
  // Truncation distance in metres; 0 = 3 voxels. Must be >= one voxel and <= 60 voxels.
  double truncation = 0.0;
  // Observation weighting.
  DepthWeighting weighting = DepthWeighting::kConstant;
  double weight_ref_depth = 1.0;  // metres, for kInverseSquare
  // Cap of the accumulated weight in observations (<= 1000): a voxel keeps adapting.
  double max_weight = 256.0;
  // Class probabilities of a pixel must sum to 1 within this tolerance; they are then normalised
  // exactly. A larger deviation, a negative or non-finite value is an error.
  double probability_tolerance = 0.01;
  // Bayesian fusion of hard labels: probability given to the observed label (the rest is spread
  // evenly). Average fusion uses one-hot vectors.
  double label_confidence = 0.9;
  // Probabilities are clamped to at least this before taking the log (Bayesian fusion).
  double min_probability = 1e-4;
  // Block allocation casts the truncation-band segment of every alloc_stride-th pixel in x and
  // y (1 = every pixel). With 4 (default, as Open3D's VoxelBlockGrid) the sampled rays of a
  // 640x480, 70 deg camera are <= 4.4 cm apart at 5 m, a fifth of a 3 cm voxel block: a block is
  // missed only where the surface clips its corner. The voxel update always uses every pixel.
  int alloc_stride = 4;
  // Worker threads; 0 = all cores (TBB default).
  int threads = 0;
  // Use the AVX2 code (voxel update, probability check) when the CPU has it (checked at run
  // time). It gives bit-identical maps and accepts exactly the same inputs as the scalar code;
  // false forces the scalar code (tests compare the two).
  bool vectorize = true;

  // Truncation in metres for a voxel size (resolves the 0 default).
  double TruncationFor(double voxel_size) const { return truncation > 0 ? truncation : 3.0 * voxel_size; }
  // Throws geosem::Error naming the bad field. voxel_size: the map's.
  void Check(double voxel_size) const;
  std::string ToString() const;
};

struct IntegrateStats {
  size_t pixels = 0;            // all pixels of the depth map
  size_t pixels_used = 0;       // finite depth within range
  size_t pixels_nonfinite = 0;  // NaN / inf depths: skipped, never fused
  size_t pixels_out_of_range = 0;  // finite but outside [min_range, max_range] (0 = invalid counts here)
  size_t pixels_no_class = 0;   // used pixels without semantic evidence (label 0 / not fused)
  size_t blocks_touched = 0;    // blocks in the truncation band of this frame
  size_t blocks_allocated = 0;  // of which newly allocated
  size_t voxels_updated = 0;    // voxels whose TSDF changed
  double alloc_ms = 0, update_ms = 0, total_ms = 0;
};

// Semantic input for one frame: at most one of scores and labels; optional per-pixel weights.
struct SemanticFrame {
  const ClassScores* scores = nullptr;  // HxWxC probabilities, C = map.num_classes()
  const LabelImage* labels = nullptr;   // ClassTable ids; ids not in the map's classes add no evidence
  // Per-pixel observation weights in [0, 1] (images of the depth map's size; docs/fusion.md,
  // "Weighting by uncertainty"): `depth_weight` multiplies the weight of the pixel's observation
  // (its TSDF update and its class evidence), `class_weight` the class evidence's alone. The
  // products are stored in units of 1/64 observation, at least one unit:
  //   w_tsdf = max(1, round(units(d) * depth_weight)),  w_class = max(1, round(w_tsdf * class_weight))
  // (PixelWeightUnits), units(d) the range weighting's (ObservationWeightUnits).
  const ImageF* depth_weight = nullptr;
  const ImageF* class_weight = nullptr;
};

class TsdfIntegrator {
 public:
  explicit TsdfIntegrator(const IntegratorOptions& options = {});
  ~TsdfIntegrator();
  TsdfIntegrator(const TsdfIntegrator&) = delete;
  TsdfIntegrator& operator=(const TsdfIntegrator&) = delete;

  const IntegratorOptions& options() const { return options_; }

  // Integrates one frame. Throws geosem::Error for invalid input (sizes, pose, camera,
  // probabilities, options vs the map). Not thread safe (one integrator per thread); the work
  // inside is parallel.
  IntegrateStats Integrate(TsdfMap* map, const DepthImage& depth, const PinholeCamera& camera,
                           const Rigid3d& cam_from_world, const SemanticFrame& semantics = {});

 private:
  struct Impl;
  struct Frame;  // one frame's inputs and the constants derived from them
  // The three stages of Integrate (as Open3D separates finding the touched blocks from the
  // update): the pixel pass (counts, the probability check, block allocation along the
  // truncation band of every used pixel; returns the first new slot, whose blocks the update
  // zeroes); the optional per-pixel pre-pass (log-probabilities for Bayesian fusion,
  // inverse-square weights); the voxel update of every touched block.
  int32_t AllocateBlocks(const Frame& f, TsdfMap* map, IntegrateStats* stats);
  void PrePass(const Frame& f);
  void UpdateBlocks(const Frame& f, int32_t first_new_slot, TsdfMap* map, IntegrateStats* stats);
  IntegratorOptions options_;
  std::unique_ptr<Impl> impl_;
};

// Validation shared by the fast and the reference integrators: throws geosem::Error for
// mismatched sizes, an invalid camera, a non-rigid pose, or class counts that do not match the map.
void CheckIntegrationInput(const TsdfMap& map, const DepthImage& depth, const PinholeCamera& camera,
                           const Rigid3d& cam_from_world, const SemanticFrame& semantics);

// True when this build and CPU can run the AVX2 voxel update (IntegratorOptions::vectorize).
bool IntegratorVectorPathAvailable();

// Stored weight units of one observation at depth d (>= 1 unit).
uint16_t ObservationWeightUnits(const IntegratorOptions& options, double depth);
// The TSDF and class weight units of a pixel at depth d with per-pixel weights wd, wc in [0, 1]
// (SemanticFrame::depth_weight / class_weight; 1 when not given).
inline void PixelWeightUnits(const IntegratorOptions& options, double depth, double wd, double wc, uint16_t* w_tsdf,
                             uint16_t* w_class) {
  const double base = ObservationWeightUnits(options, depth);
  const double t = std::max(1.0, std::floor(base * wd + 0.5));
  *w_tsdf = static_cast<uint16_t>(t);
  *w_class = static_cast<uint16_t>(std::max(1.0, std::floor(t * wc + 0.5)));
}

}  // namespace geosem
