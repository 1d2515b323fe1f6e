#include "geosem/integrate/integrator.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GEOSEM_INTEGRATE_AVX2 1
#include <immintrin.h>
#else
#define GEOSEM_INTEGRATE_AVX2 0
#endif

#include "geosem/core/error.h"
#include "geosem/core/parallel.h"
#include "geosem/core/timing.h"

namespace geosem {

void IntegratorOptions::Check(double voxel_size) const {
  GEOSEM_CHECK(std::isfinite(voxel_size) && voxel_size > 0, "--voxel must be positive metres, got ",
               voxel_size);
  GEOSEM_CHECK(std::isfinite(min_range) && min_range > 0,
               "--range min,max: the minimum (IntegratorOptions.min_range) must be > 0 metres, got ", min_range);
  GEOSEM_CHECK(std::isfinite(max_range) && max_range > min_range,
               "--range min,max: the maximum (IntegratorOptions.max_range) must be finite and above the minimum (", min_range, "), got ",
               max_range);
  GEOSEM_CHECK(std::isfinite(truncation) && truncation >= 0,
               "--trunc (IntegratorOptions.truncation) must be >= 0 metres (0 = 3 voxels), got ", truncation);
  const double trunc = TruncationFor(voxel_size);
  GEOSEM_CHECK(trunc >= voxel_size * (1 - 1e-9), "--trunc (IntegratorOptions.truncation): ", trunc,
               " m is below one voxel (", voxel_size, " m)");
  GEOSEM_CHECK(trunc <= 60 * voxel_size, "--trunc (IntegratorOptions.truncation): ", trunc, " m is above 60 voxels (",
               60 * voxel_size, " m), the map's distance range");
  GEOSEM_CHECK(weighting == DepthWeighting::kConstant || weighting == DepthWeighting::kInverseSquare,
               "--weighting (IntegratorOptions.weighting) expects constant or inverse-square");
  GEOSEM_CHECK(std::isfinite(weight_ref_depth) && weight_ref_depth > 0,
               "--weight-ref-depth must be > 0 metres, got ", weight_ref_depth);
  GEOSEM_CHECK(std::isfinite(max_weight) && max_weight >= 1 && max_weight <= 1000,
               "--max-weight (IntegratorOptions.max_weight) must be 1..1000 observations, got ", max_weight);
  GEOSEM_CHECK(
      std::isfinite(probability_tolerance) && probability_tolerance >= 0 && probability_tolerance < 1,
      "IntegratorOptions.probability_tolerance: expected 0 <= tol < 1, got ", probability_tolerance);
  GEOSEM_CHECK(label_confidence > 0 && label_confidence < 1,
               "IntegratorOptions.label_confidence: expected 0 < p < 1, got ", label_confidence);
  GEOSEM_CHECK(min_probability > 0 && min_probability < 1,
               "IntegratorOptions.min_probability: expected 0 < p < 1, got ", min_probability);
  GEOSEM_CHECK(alloc_stride >= 1 && alloc_stride <= 16,
               "--alloc-stride (IntegratorOptions.alloc_stride) must be 1..16, got ", alloc_stride);
  GEOSEM_CHECK(threads >= 0, "--threads (IntegratorOptions.threads) must be >= 0 (0 = all cores), got ", threads);
}

std::string IntegratorOptions::ToString() const {
  std::ostringstream os;
  os << "range=[" << min_range << ", " << max_range << "] truncation=" << truncation
     << " weighting=" << (weighting == DepthWeighting::kConstant ? "constant" : "inverse-square")
     << " weight_ref_depth=" << weight_ref_depth << " max_weight=" << max_weight
     << " probability_tolerance=" << probability_tolerance << " label_confidence=" << label_confidence
     << " alloc_stride=" << alloc_stride << " threads=" << threads;
  return os.str();
}

void CheckIntegrationInput(const TsdfMap& map, const DepthImage& depth, const PinholeCamera& camera,
                           const Rigid3d& cam_from_world, const SemanticFrame& sem) {
  camera.Check("integrate: camera");
  GEOSEM_CHECK(depth.width() == camera.width && depth.height() == camera.height, "integrate: depth map is ",
               depth.width(), "x", depth.height(), " but the camera is ", camera.width, "x", camera.height);
  const double qn = cam_from_world.rotation.norm();
  GEOSEM_CHECK(std::isfinite(qn) && std::abs(qn - 1.0) <= 1e-6,
               "integrate: cam_from_world is not a rigid transform (rotation quaternion norm ", qn,
               ", expected 1)");
  GEOSEM_CHECK(cam_from_world.translation.allFinite(),
               "integrate: cam_from_world has a non-finite translation");
  GEOSEM_CHECK(!(sem.scores && sem.labels), "integrate: give class scores or labels, not both");
  if (sem.labels) {
    GEOSEM_CHECK(sem.labels->SameSize(depth), "integrate: label image is ", sem.labels->width(), "x",
                 sem.labels->height(), " but the depth map is ", depth.width(), "x", depth.height());
    GEOSEM_CHECK(map.num_classes() > 0, "integrate: labels given but the map fuses no classes");
  }
  if (sem.scores) {
    GEOSEM_CHECK(sem.scores->width == depth.width() && sem.scores->height == depth.height(),
                 "integrate: class scores are ", sem.scores->width, "x", sem.scores->height,
                 " but the depth map is ", depth.width(), "x", depth.height());
    GEOSEM_CHECK(sem.scores->num_classes == map.num_classes(), "integrate: class scores have ",
                 sem.scores->num_classes, " channels but the map fuses ", map.num_classes(), " classes");
    GEOSEM_CHECK(sem.scores->data.size() ==
                     static_cast<size_t>(sem.scores->width) * sem.scores->height * sem.scores->num_classes,
                 "integrate: class scores hold ", sem.scores->data.size(),
                 " values, expected width*height*channels");
  }
  for (const auto& [im, name] : {std::pair{sem.depth_weight, "depth"}, std::pair{sem.class_weight, "class"}}) {
    if (!im) continue;
    GEOSEM_CHECK(im->SameSize(depth), "integrate: ", name, " weight image is ", im->width(), "x", im->height(),
                 " but the depth map is ", depth.width(), "x", depth.height());
    for (size_t i = 0; i < im->size(); ++i) {
      const float v = im->data()[i];
      GEOSEM_CHECK(std::isfinite(v) && v >= 0 && v <= 1, "integrate: ", name, " weight at pixel (", i % depth.width(),
                   ", ", i / depth.width(), ") is ", v, " (must be in [0, 1])");
    }
  }
}

uint16_t ObservationWeightUnits(const IntegratorOptions& o, double depth) {
  double w = 1.0;
  if (o.weighting == DepthWeighting::kInverseSquare)
    w = std::min(1.0, (o.weight_ref_depth / depth) * (o.weight_ref_depth / depth));
  const double units = std::floor(w * TsdfMap::kWeightUnits + 0.5);
  return static_cast<uint16_t>(std::max(1.0, units));
}

namespace {

inline int RoundF(float x) { return static_cast<int>(std::floor(x + 0.5f)); }

struct AllocLocal {
  BlockHashTable keys{1024};
  uint64_t cache[64];
  size_t used = 0, nonfinite = 0, out_of_range = 0, no_class = 0;
  int64_t first_bad = std::numeric_limits<int64_t>::max();  // first pixel with invalid probabilities
  AllocLocal() { std::fill(cache, cache + 64, BlockHashTable::kEmpty); }
};

struct UpdateLocal {
  size_t voxels = 0;
};

// Sum of a pixel's C class values: for 9 classes in a fixed pairwise order, the order of the
// AVX2 reduction below ((q0+q4)+(q2+q6)) + ((q1+q5)+(q3+q7)) + q8, so the scalar and the vector
// check accept exactly the same pixels; otherwise in channel order. The one normaliser of the
// check, the average fusion and the Bayesian log-probabilities.
inline float ClassSum(const float* q, int C) {
  if (C == 9) return (((q[0] + q[4]) + (q[2] + q[6])) + ((q[1] + q[5]) + (q[3] + q[7]))) + q[8];
  float sum = 0;
  for (int c = 0; c < C; ++c) sum += q[c];
  return sum;
}

// True if a pixel's class values are finite, in [0, 2] and sum to 1 within tol.
inline bool ProbabilitiesOk(const float* q, int C, float tol) {
  bool ok = true;
  for (int c = 0; c < C; ++c) ok &= (q[c] >= 0.0f) & (q[c] <= 2.0f);  // false for NaN and inf
  return ok && std::abs(ClassSum(q, C) - 1.0f) <= tol;
}

#if GEOSEM_INTEGRATE_AVX2
bool CpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}

// ProbabilitiesOk for 9 classes, one image row, with AVX2 (same operations, same order); returns the
// first used pixel whose values fail, or -1.
__attribute__((target("avx2"))) int CheckProbabilityRow9Avx2(const float* q, const float* drow, int W,
                                                             float dmin, float dmax, float tol) {
  const __m256 zero = _mm256_setzero_ps(), two = _mm256_set1_ps(2.0f);
  for (int x = 0; x < W; ++x, q += 9) {
    const float d = drow[x];
    if (!(d >= dmin && d <= dmax)) continue;
    const __m256 v = _mm256_loadu_ps(q);
    const int in_range = _mm256_movemask_ps(
        _mm256_and_ps(_mm256_cmp_ps(v, zero, _CMP_GE_OQ), _mm256_cmp_ps(v, two, _CMP_LE_OQ)));
    const __m128 a = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));  // q0+q4 .. q3+q7
    const __m128 b = _mm_add_ps(a, _mm_movehl_ps(a, a));  // (q0+q4)+(q2+q6), ..
    const float sum = _mm_cvtss_f32(_mm_add_ss(b, _mm_shuffle_ps(b, b, 1))) + q[8];
    const bool ok = in_range == 0xff && q[8] >= 0.0f && q[8] <= 2.0f && std::abs(sum - 1.0f) <= tol;
    if (!ok) return x;
  }
  return -1;
}
#endif

// First used pixel of a row whose class values fail ProbabilitiesOk, or -1.
template <int kC>
int CheckProbabilityRow(const float* q, const float* drow, int W, int C, float dmin, float dmax, float tol,
                        bool vector_path) {
#if GEOSEM_INTEGRATE_AVX2
  if (kC == 9 && vector_path) return CheckProbabilityRow9Avx2(q, drow, W, dmin, dmax, tol);
#endif
  const int CC = kC > 0 ? kC : C;
  for (int x = 0; x < W; ++x) {
    const float d = drow[x];
    if (!(d >= dmin && d <= dmax)) continue;
    if (!ProbabilitiesOk(q + static_cast<size_t>(x) * CC, CC, tol)) return x;
  }
  return -1;
}

// Everything the voxel update of one frame needs (camera, thresholds, inputs).
struct UpdateParams {
  Eigen::Vector3f dx, dy, dz;  // camera-frame step of one voxel along world x, y, z
  float fx, fy, cx, cy, fW, fH;
  int W;
  float dmin, dmax, trunc, dist_scale, maxw, const_w;
  const float* depth;
  const uint16_t* pixel_w;  // per-pixel weight units (inverse-square / per-pixel weights), else null
  const uint16_t* pixel_sw; // per-pixel class-evidence weight units (class_weight), else null
  // Semantics.
  int C;
  bool use_labels, use_scores, bayes;
  const int8_t* label_lut;
  const uint8_t* labels;
  const float* scores;      // HxWxC probabilities (validated)
  const float* log_probs;   // HxWxC, Bayesian fusion of probabilities
  float log_hit, log_miss;  // Bayesian fusion of hard labels
};

// Fuses pixel p's class evidence with observation weight w into one voxel's scores s and
// semantic weight *semw. Shared by the scalar and the vector update, so both give identical bits.
template <int kC>
inline void FuseVoxelSemantics(const UpdateParams& P, size_t p, float w, uint16_t* s, uint16_t* semw) {
  // w: the observation's TSDF weight; the class evidence's own when class weights were given.
  const int CC = kC > 0 ? kC : P.C;
  if (P.pixel_sw) w = static_cast<float>(P.pixel_sw[p]);
  int label_c = -1;
  if (P.use_labels) {
    label_c = P.label_lut[P.labels[p]];
    if (label_c < 0) return;
  } else if (!P.use_scores) {
    return;
  }
  const float Ws = *semw;
  if (!P.bayes) {
    // Stored values are non-negative: (int)(x + 0.5) rounds like floor(x + 0.5).
    if (P.use_labels) {
      if (Ws == 0) {
        for (int c = 0; c < CC; ++c) s[c] = 0;
        s[label_c] = 65535;
      } else {
        const float r = 1.0f / (Ws + w);
        const float a = Ws * r, bb = w * TsdfMap::kScoreOne * r;
        const float hit = a * s[label_c] + bb;
        for (int c = 0; c < CC; ++c) s[c] = static_cast<uint16_t>(static_cast<int>(a * s[c] + 0.5f));
        s[label_c] = static_cast<uint16_t>(std::min(65535, static_cast<int>(hit + 0.5f)));
      }
    } else {
      const float* q = P.scores + p * CC;
      const float sum = ClassSum(q, CC);  // checked by the pixel pass: within tolerance of 1
      if (Ws == 0) {
        const float k = TsdfMap::kScoreOne / sum;
        for (int c = 0; c < CC; ++c)
          s[c] = static_cast<uint16_t>(std::min(65535, static_cast<int>(q[c] * k + 0.5f)));
      } else {
        // One division: a = Ws / (Ws + w), b = w * kScoreOne / ((Ws + w) * sum).
        const float r = 1.0f / ((Ws + w) * sum);
        const float a = Ws * sum * r, bb = w * TsdfMap::kScoreOne * r;
        for (int c = 0; c < CC; ++c)
          s[c] = static_cast<uint16_t>(std::min(65535, static_cast<int>(a * s[c] + bb * q[c] + 0.5f)));
      }
    }
  } else {
    float L[64];
    const float wobs = w / TsdfMap::kWeightUnits;
    const float* lp = P.use_scores ? P.log_probs + p * CC : nullptr;
    float m = -std::numeric_limits<float>::infinity();
    for (int c = 0; c < CC; ++c) {
      const float prior = Ws == 0 ? 0.0f : (s[c] - TsdfMap::kScoreOne) / TsdfMap::kLogScoreUnits;
      const float obs = lp ? lp[c] : (c == label_c ? P.log_hit : P.log_miss);
      L[c] = prior + wobs * obs;
      m = std::max(m, L[c]);
    }
    for (int c = 0; c < CC; ++c)
      s[c] = static_cast<uint16_t>(
          std::max(0, RoundF(TsdfMap::kScoreOne + TsdfMap::kLogScoreUnits * (L[c] - m))));
  }
  *semw = static_cast<uint16_t>(std::min(Ws + w, P.maxw));
}

// Camera-frame position of voxel (0, j, k) of a block whose voxel (0, 0, 0) is at `base`.
inline Eigen::Vector3f RowStart(const UpdateParams& P, const Eigen::Vector3f& base, int j, int k) {
  return base + P.dy * static_cast<float>(j) + P.dz * static_cast<float>(k);
}

// Scalar update of one block; returns the number of voxels whose TSDF changed.
template <int kC>
size_t UpdateBlockScalar(const UpdateParams& P, const Eigen::Vector3f& base, int16_t* dist, uint16_t* wgt,
                         uint8_t* views, uint16_t* semw, uint16_t* scores) {
  const int CC = kC > 0 ? kC : P.C;
  size_t updated = 0;
  for (int k = 0; k < 8; ++k) {
    for (int j = 0; j < 8; ++j) {
      const Eigen::Vector3f row = RowStart(P, base, j, k);
      const int vrow = 8 * j + 64 * k;
      for (int i = 0; i < 8; ++i) {
        const float fi = static_cast<float>(i);
        const float px = row.x() + P.dx.x() * fi, py = row.y() + P.dx.y() * fi, pz = row.z() + P.dx.z() * fi;
        if (!(pz > 1e-4f)) continue;
        const float inv_z = 1.0f / pz;
        // Nearest pixel: floor(u + 0.5); truncation equals floor for the non-negative values
        // that pass the range test.
        const float uf = P.fx * px * inv_z + P.cx + 0.5f, vf = P.fy * py * inv_z + P.cy + 0.5f;
        if (!(uf >= 0.0f && uf < P.fW && vf >= 0.0f && vf < P.fH)) continue;
        const int u = static_cast<int>(uf), v = static_cast<int>(vf);
        const size_t p = static_cast<size_t>(v) * P.W + u;
        const float d = P.depth[p];
        if (!(d >= P.dmin && d <= P.dmax)) continue;
        const float sdf = d - pz;
        if (sdf < -P.trunc) continue;
        const float tsdf = std::min(sdf, P.trunc);
        const int vi = vrow + i;
        const float w = P.pixel_w ? static_cast<float>(P.pixel_w[p]) : P.const_w;
        const float W0 = wgt[vi];
        const float T = tsdf * P.dist_scale;
        if (W0 == 0) {
          dist[vi] = static_cast<int16_t>(RoundF(T));
        } else {
          dist[vi] = static_cast<int16_t>(RoundF((W0 * dist[vi] + w * T) / (W0 + w)));
        }
        wgt[vi] = static_cast<uint16_t>(std::min(W0 + w, P.maxw));
        views[vi] = static_cast<uint8_t>(views[vi] + (views[vi] < 255));
        ++updated;
        if (!(sdf < P.trunc) || CC == 0) continue;
        FuseVoxelSemantics<kC>(P, p, w, scores + static_cast<size_t>(vi) * CC, semw + vi);
      }
    }
  }
  return updated;
}

#if GEOSEM_INTEGRATE_AVX2
// AVX2 update of one block: the 8 voxels of a block row at once (projection, depth gather,
// TSDF and weight update); the semantic fusion of the voxels in the band is the scalar
// FuseVoxelSemantics. Every lane performs the scalar path's IEEE operations in the same order
// (no FMA: this file is built with -ffp-contract=off), so the results are bit-identical to
// UpdateBlockScalar; integrator_test checks it.
template <int kC>
__attribute__((target("avx2"))) size_t UpdateBlockAvx2(const UpdateParams& P, const Eigen::Vector3f& base,
                                                       int16_t* dist, uint16_t* wgt, uint8_t* views,
                                                       uint16_t* semw, uint16_t* scores) {
  const int CC = kC > 0 ? kC : P.C;
  const bool fuse_sem = CC > 0 && (P.use_labels || P.use_scores);
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 dxx = _mm256_mul_ps(_mm256_set1_ps(P.dx.x()), lane);
  const __m256 dxy = _mm256_mul_ps(_mm256_set1_ps(P.dx.y()), lane);
  const __m256 dxz = _mm256_mul_ps(_mm256_set1_ps(P.dx.z()), lane);
  const __m256 zmin = _mm256_set1_ps(1e-4f), one = _mm256_set1_ps(1.0f), half = _mm256_set1_ps(0.5f);
  const __m256 zero = _mm256_setzero_ps();
  const __m256 fx = _mm256_set1_ps(P.fx), fy = _mm256_set1_ps(P.fy), cx = _mm256_set1_ps(P.cx),
               cy = _mm256_set1_ps(P.cy), fW = _mm256_set1_ps(P.fW), fH = _mm256_set1_ps(P.fH);
  const __m256 dmin = _mm256_set1_ps(P.dmin), dmax = _mm256_set1_ps(P.dmax);
  const __m256 trunc = _mm256_set1_ps(P.trunc), ntrunc = _mm256_set1_ps(-P.trunc);
  const __m256 dist_scale = _mm256_set1_ps(P.dist_scale), maxw = _mm256_set1_ps(P.maxw);
  const __m256 const_w = _mm256_set1_ps(P.const_w);
  const __m256i Wv = _mm256_set1_epi32(P.W), lo16 = _mm256_set1_epi32(0xffff);
  size_t updated = 0;
  alignas(32) int32_t pix[8];
  alignas(32) float wl[8];
  for (int k = 0; k < 8; ++k) {
    for (int j = 0; j < 8; ++j) {
      const Eigen::Vector3f row = RowStart(P, base, j, k);
      const int vrow = 8 * j + 64 * k;
      const __m256 px = _mm256_add_ps(_mm256_set1_ps(row.x()), dxx);
      const __m256 py = _mm256_add_ps(_mm256_set1_ps(row.y()), dxy);
      const __m256 pz = _mm256_add_ps(_mm256_set1_ps(row.z()), dxz);
      __m256 m = _mm256_cmp_ps(pz, zmin, _CMP_GT_OQ);
      if (_mm256_movemask_ps(m) == 0) continue;
      const __m256 inv_z = _mm256_div_ps(one, pz);
      const __m256 uf = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(fx, px), inv_z), cx), half);
      const __m256 vf = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(fy, py), inv_z), cy), half);
      m = _mm256_and_ps(
          m, _mm256_and_ps(_mm256_cmp_ps(uf, zero, _CMP_GE_OQ), _mm256_cmp_ps(uf, fW, _CMP_LT_OQ)));
      m = _mm256_and_ps(
          m, _mm256_and_ps(_mm256_cmp_ps(vf, zero, _CMP_GE_OQ), _mm256_cmp_ps(vf, fH, _CMP_LT_OQ)));
      if (_mm256_movemask_ps(m) == 0) continue;
      const __m256i mi = _mm256_castps_si256(m);
      const __m256i p = _mm256_and_si256(
          _mm256_add_epi32(_mm256_mullo_epi32(_mm256_cvttps_epi32(vf), Wv), _mm256_cvttps_epi32(uf)), mi);
      const __m256 d = _mm256_mask_i32gather_ps(zero, P.depth, p, m, 4);
      m = _mm256_and_ps(
          m, _mm256_and_ps(_mm256_cmp_ps(d, dmin, _CMP_GE_OQ), _mm256_cmp_ps(d, dmax, _CMP_LE_OQ)));
      const __m256 sdf = _mm256_sub_ps(d, pz);
      m = _mm256_and_ps(m, _mm256_cmp_ps(sdf, ntrunc, _CMP_NLT_UQ));  // scalar: skip if sdf < -trunc
      const int mbits = _mm256_movemask_ps(m);
      if (mbits == 0) continue;
      // std::min(sdf, trunc) is (trunc < sdf) ? trunc : sdf.
      const __m256 tsdf = _mm256_blendv_ps(sdf, trunc, _mm256_cmp_ps(trunc, sdf, _CMP_LT_OQ));
      __m256 w = const_w;
      if (P.pixel_w) {
        // 32-bit gathers at 2-byte offsets (pixel_w has one element of padding).
        const __m256i g = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(),
                                                      reinterpret_cast<const int*>(P.pixel_w), p, mi, 2);
        w = _mm256_cvtepi32_ps(_mm256_and_si256(g, lo16));
      }
      const __m128i wgt_old = _mm_loadu_si128(reinterpret_cast<const __m128i*>(wgt + vrow));
      const __m128i dist_old = _mm_loadu_si128(reinterpret_cast<const __m128i*>(dist + vrow));
      const __m256 W0 = _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(wgt_old));
      const __m256 D0 = _mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(dist_old));
      const __m256 T = _mm256_mul_ps(tsdf, dist_scale);
      const __m256 avg =
          _mm256_div_ps(_mm256_add_ps(_mm256_mul_ps(W0, D0), _mm256_mul_ps(w, T)), _mm256_add_ps(W0, w));
      const __m256 nd = _mm256_blendv_ps(avg, T, _mm256_cmp_ps(W0, zero, _CMP_EQ_OQ));
      const __m256i ndi = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_add_ps(nd, half)));
      const __m256 sw = _mm256_add_ps(W0, w);
      const __m256i nwi =
          _mm256_cvttps_epi32(_mm256_blendv_ps(sw, maxw, _mm256_cmp_ps(maxw, sw, _CMP_LT_OQ)));
      const __m256i mf = _mm256_castps_si256(m);  // the voxels updated
      const __m128i m16 = _mm_packs_epi32(_mm256_castsi256_si128(mf), _mm256_extracti128_si256(mf, 1));
      const __m128i dist_new = _mm_packs_epi32(_mm256_castsi256_si128(ndi), _mm256_extracti128_si256(ndi, 1));
      const __m128i wgt_new = _mm_packus_epi32(_mm256_castsi256_si128(nwi), _mm256_extracti128_si256(nwi, 1));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dist + vrow), _mm_blendv_epi8(dist_old, dist_new, m16));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(wgt + vrow), _mm_blendv_epi8(wgt_old, wgt_new, m16));
      // views + 1 (saturating) where updated: the 8 lanes' masks as bytes, 0xFF -> 1.
      const __m128i m8 = _mm_packs_epi16(m16, m16);
      const __m128i views_old = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(views + vrow));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(views + vrow),
                       _mm_adds_epu8(views_old, _mm_and_si128(m8, _mm_set1_epi8(1))));
      updated += static_cast<size_t>(__builtin_popcount(static_cast<unsigned>(mbits)));
      if (!fuse_sem) continue;
      int sbits = mbits & _mm256_movemask_ps(_mm256_cmp_ps(sdf, trunc, _CMP_LT_OQ));
      if (sbits == 0) continue;
      _mm256_store_si256(reinterpret_cast<__m256i*>(pix), p);
      _mm256_store_ps(wl, w);
      while (sbits) {
        const int i = __builtin_ctz(static_cast<unsigned>(sbits));
        sbits &= sbits - 1;
        const int vi = vrow + i;
        FuseVoxelSemantics<kC>(P, static_cast<size_t>(pix[i]), wl[i], scores + static_cast<size_t>(vi) * CC,
                               semw + vi);
      }
    }
  }
  return updated;
}

#endif

}  // namespace

bool IntegratorVectorPathAvailable() {
#if GEOSEM_INTEGRATE_AVX2
  return CpuHasAvx2();
#else
  return false;
#endif
}

struct TsdfIntegrator::Impl {
  ThreadLimit limit;  // IntegratorOptions::threads, one arena for every frame
  std::vector<uint8_t> touched_flag;
  std::vector<int32_t> touched;
  std::vector<uint64_t> new_keys;
  std::vector<float> log_probs;   // per pixel x C, Bayesian fusion
  std::vector<uint16_t> pixel_w;  // per pixel weight units (inverse-square weighting, per-pixel weights)
  std::vector<uint16_t> pixel_sw; // per pixel class-evidence weight units (class_weight)
};

TsdfIntegrator::TsdfIntegrator(const IntegratorOptions& options) : options_(options), impl_(new Impl) {
  GEOSEM_CHECK(options.threads >= 0, "--threads (IntegratorOptions.threads) must be >= 0 (0 = all cores), got ", options.threads);
  impl_->limit = ThreadLimit(options.threads);
}

TsdfIntegrator::~TsdfIntegrator() = default;

struct TsdfIntegrator::Frame {
  const DepthImage& depth;
  const PinholeCamera& camera;
  const SemanticFrame& sem;
  Rigid3d pose;  // cam_from_world, rotation normalised
  double vs = 0;
  int W = 0, H = 0, C = 0;
  float dmin = 0, dmax = 0, trunc = 0;
  bool use_scores = false, use_labels = false, bayes = false, inv_sq = false, vector_path = false;
  bool per_pixel_w = false;  // pixel_w holds every used pixel's units (inverse-square or weights given)
  bool per_pixel_sw = false; // pixel_sw too (class weights given)
  int8_t label_lut[256] = {};
  const uint8_t* lab = nullptr;
};

IntegrateStats TsdfIntegrator::Integrate(TsdfMap* map, const DepthImage& depth, const PinholeCamera& camera,
                                         const Rigid3d& cam_from_world, const SemanticFrame& sem) {
  GEOSEM_CHECK(map != nullptr, "integrate: map is null");
  Stopwatch total_watch;
  Frame f{depth, camera, sem, Rigid3d()};
  f.vs = map->voxel_size();
  options_.Check(f.vs);
  CheckIntegrationInput(*map, depth, camera, cam_from_world, sem);
  f.pose = Rigid3d(cam_from_world.rotation.normalized(), cam_from_world.translation);
  f.W = depth.width();
  f.H = depth.height();
  f.C = map->num_classes();
  f.dmin = static_cast<float>(options_.min_range);
  f.dmax = static_cast<float>(options_.max_range);
  f.trunc = static_cast<float>(options_.TruncationFor(f.vs));
  f.use_scores = sem.scores != nullptr && f.C > 0;
  f.use_labels = sem.labels != nullptr && f.C > 0;
  f.bayes = map->semantic_fusion() == SemanticFusion::kBayesian;
  f.inv_sq = options_.weighting == DepthWeighting::kInverseSquare;
  f.per_pixel_w = f.inv_sq || sem.depth_weight || sem.class_weight;
  f.per_pixel_sw = sem.class_weight != nullptr && (f.use_scores || f.use_labels);
  std::fill(f.label_lut, f.label_lut + 256, static_cast<int8_t>(-1));
  for (int c = 0; c < f.C; ++c) f.label_lut[map->class_ids()[c]] = static_cast<int8_t>(c);
  f.lab = f.use_labels ? sem.labels->data() : nullptr;
  f.vector_path = options_.vectorize && IntegratorVectorPathAvailable();
  IntegrateStats stats;
  stats.pixels = static_cast<size_t>(f.W) * f.H;
  impl_->limit.Run([&] {
    const int32_t first_new_slot = AllocateBlocks(f, map, &stats);
    PrePass(f);
    UpdateBlocks(f, first_new_slot, map, &stats);
  });
  stats.total_ms = total_watch.ElapsedMs();
  return stats;
}

int32_t TsdfIntegrator::AllocateBlocks(const Frame& f, TsdfMap* map, IntegrateStats* out) {
  const DepthImage& depth = f.depth;
  const PinholeCamera& camera = f.camera;
  const SemanticFrame& sem = f.sem;
  const double vs = f.vs;
  const int W = f.W, H = f.H, C = f.C;
  const float dmin = f.dmin, dmax = f.dmax, trunc = f.trunc;
  const bool use_scores = f.use_scores, vector_path = f.vector_path;
  const int8_t* label_lut = f.label_lut;
  const uint8_t* lab = f.lab;
  const Rigid3d& pose = f.pose;
  Impl& im = *impl_;
  IntegrateStats& stats = *out;
  // ---- Block allocation from the truncation band of every used pixel.
  Stopwatch alloc_watch;
  const Rigid3d world_from_cam = pose.Inverse();
  const Eigen::Matrix3d Rwc = world_from_cam.R();
  const double inv_bs = 1.0 / (vs * TsdfMap::kBlockSide);
  // q(z) = (z * dir_w + t_wc) * inv_bs + 1/16 in block coordinates.
  const Eigen::Vector3f tq =
      (world_from_cam.translation * inv_bs).cast<float>() + Eigen::Vector3f::Constant(1.0f / 16);
  const Eigen::Vector3d col0 = Rwc.col(0) * (inv_bs / camera.fx);
  const int stride = options_.alloc_stride;
  tbb::enumerable_thread_specific<AllocLocal> alloc_locals;
  const float tol = static_cast<float>(options_.probability_tolerance);
  const float* sc_in = use_scores ? sem.scores->data.data() : nullptr;
  // One pass over all pixels: counts, the check of every used pixel's class probabilities (so
  // an invalid frame is rejected before the map changes), and the block allocation rays.
  auto pixel_pass = [&](auto class_count) {
    constexpr int kC = decltype(class_count)::value;
    const int CC = kC > 0 ? kC : C;
    ParallelFor(static_cast<size_t>(H), 0, 4, [&](size_t y0, size_t y1) {
      AllocLocal& L = alloc_locals.local();
      for (int y = static_cast<int>(y0); y < static_cast<int>(y1); ++y) {
        const float* drow = depth.row(y);
        const bool cast_row = y % stride == 0;
        const Eigen::Vector3d row0 =
            Rwc * Eigen::Vector3d(-camera.cx / camera.fx, (y - camera.cy) / camera.fy, 1.0) * inv_bs;
        // Counts (local, so the loop keeps them in registers).
        size_t used = 0, nonfinite = 0;
        for (int x = 0; x < W; ++x) {
          const float d = drow[x];
          used += (d >= dmin) & (d <= dmax);
          nonfinite += !std::isfinite(d);
        }
        L.used += used;
        L.nonfinite += nonfinite;
        L.out_of_range += static_cast<size_t>(W) - used - nonfinite;
        if (lab) {
          const uint8_t* lrow = lab + static_cast<size_t>(y) * W;
          size_t no_class = 0;
          for (int x = 0; x < W; ++x)
            no_class += (drow[x] >= dmin) & (drow[x] <= dmax) & (label_lut[lrow[x]] < 0);
          L.no_class += no_class;
        }
        if (sc_in) {
          const int bad = CheckProbabilityRow<kC>(sc_in + static_cast<size_t>(y) * W * CC, drow, W, CC,
                                                  dmin, dmax, tol, vector_path);
          if (bad >= 0) L.first_bad = std::min(L.first_bad, static_cast<int64_t>(y) * W + bad);
        }
        if (!cast_row) continue;
        for (int x = 0; x < W; x += stride) {
          const float d = drow[x];
          if (!(d >= dmin && d <= dmax)) continue;
          const Eigen::Vector3f dir = (row0 + col0 * x).cast<float>();
          const float z0 = std::max(d - trunc, 1e-3f), z1 = d + trunc;
          const Eigen::Vector3f q0 = dir * z0 + tq, q1 = dir * z1 + tq;
          int b[3] = {static_cast<int>(std::floor(q0.x())), static_cast<int>(std::floor(q0.y())),
                      static_cast<int>(std::floor(q0.z()))};
          const int e[3] = {static_cast<int>(std::floor(q1.x())), static_cast<int>(std::floor(q1.y())),
                            static_cast<int>(std::floor(q1.z()))};
          auto insert = [&](int bx, int by, int bz) {
            const uint64_t key = PackBlockKey(bx, by, bz);
            uint64_t& c = L.cache[(key ^ (key >> 21) ^ (key >> 42)) & 63];
            if (c == key) return;
            c = key;
            L.keys.Insert(key, 0);
          };
          insert(b[0], b[1], b[2]);
          int steps = std::abs(e[0] - b[0]) + std::abs(e[1] - b[1]) + std::abs(e[2] - b[2]);
          if (steps == 0) continue;
          const float dq[3] = {q1.x() - q0.x(), q1.y() - q0.y(), q1.z() - q0.z()};
          const float qq0[3] = {q0.x(), q0.y(), q0.z()};
          int step[3];
          float tmax[3], tdelta[3];
          for (int a = 0; a < 3; ++a) {
            step[a] = e[a] > b[a] ? 1 : (e[a] < b[a] ? -1 : 0);
            if (step[a] == 0) {
              tmax[a] = std::numeric_limits<float>::infinity();
              tdelta[a] = 0;
            } else {
              const float next = static_cast<float>(step[a] > 0 ? b[a] + 1 : b[a]);
              tmax[a] = (next - qq0[a]) / dq[a];
              tdelta[a] = static_cast<float>(step[a]) / dq[a];
            }
          }
          while (steps-- > 0) {
            int a = 0;
            if (tmax[1] < tmax[a]) a = 1;
            if (tmax[2] < tmax[a]) a = 2;
            b[a] += step[a];
            tmax[a] += tdelta[a];
            if (b[a] == e[a]) tmax[a] = std::numeric_limits<float>::infinity();
            insert(b[0], b[1], b[2]);
          }
        }
      }
    });
  };
  if (C == 9)
    pixel_pass(std::integral_constant<int, 9>{});
  else
    pixel_pass(std::integral_constant<int, 0>{});
  int64_t first_bad = std::numeric_limits<int64_t>::max();
  for (const AllocLocal& L : alloc_locals) first_bad = std::min(first_bad, L.first_bad);
  if (first_bad != std::numeric_limits<int64_t>::max()) {
    const int64_t p = first_bad;
    const float* q = sem.scores->data.data() + p * C;
    double sum = 0;
    std::ostringstream vals;
    for (int c = 0; c < C; ++c) {
      sum += q[c];
      vals << (c ? ", " : "") << q[c];
    }
    Fail("integrate: class probabilities at pixel (", p % W, ", ", p / W, ") are (", vals.str(), "), sum ",
         sum, "; expected non-negative finite values summing to 1 within ", options_.probability_tolerance);
  }

  // Merge: touched blocks, and new keys allocated in ascending key order.
  im.touched.clear();
  im.new_keys.clear();
  im.touched_flag.assign(map->num_blocks(), 0);
  for (AllocLocal& L : alloc_locals) {
    stats.pixels_used += L.used;
    stats.pixels_nonfinite += L.nonfinite;
    stats.pixels_out_of_range += L.out_of_range;
    stats.pixels_no_class += L.no_class;
    L.keys.ForEach([&](uint64_t key, int32_t) {
      const int32_t s = map->FindBlock(key);
      if (s < 0) {
        im.new_keys.push_back(key);
      } else if (!im.touched_flag[s]) {
        im.touched_flag[s] = 1;
        im.touched.push_back(s);
      }
    });
  }
  std::sort(im.new_keys.begin(), im.new_keys.end());
  im.new_keys.erase(std::unique(im.new_keys.begin(), im.new_keys.end()), im.new_keys.end());
  // New blocks are zeroed by their update task (in parallel, right before the update).
  const int32_t first_new_slot = map->num_blocks();
  for (uint64_t key : im.new_keys) im.touched.push_back(map->AllocateBlock(key, /*zero=*/false));
  std::sort(im.touched.begin(), im.touched.end());
  stats.blocks_allocated = im.new_keys.size();
  stats.blocks_touched = im.touched.size();
  stats.alloc_ms = alloc_watch.ElapsedMs();
  return first_new_slot;
}

void TsdfIntegrator::PrePass(const Frame& f) {
  const DepthImage& depth = f.depth;
  const SemanticFrame& sem = f.sem;
  const int W = f.W, H = f.H, C = f.C;
  const float dmin = f.dmin, dmax = f.dmax;
  const bool use_scores = f.use_scores, bayes = f.bayes, per_w = f.per_pixel_w, per_sw = f.per_pixel_sw;
  const float* wd_img = sem.depth_weight ? sem.depth_weight->data() : nullptr;
  const float* wc_img = sem.class_weight ? sem.class_weight->data() : nullptr;
  const size_t pixels = static_cast<size_t>(W) * H;
  Impl& im = *impl_;
  // ---- Pre-pass (options only): log-probabilities for Bayesian fusion, per-pixel weights for
  // inverse-square weighting. The probabilities were validated by the pixel pass above.
  if ((use_scores && bayes) || per_w) {
    if (use_scores && bayes) im.log_probs.resize(pixels * C);
    if (per_w) im.pixel_w.assign(pixels + 1, 0);  // +1: the vector path's 32-bit gathers
    if (per_sw) im.pixel_sw.assign(pixels, 0);
    const float logmin = static_cast<float>(std::log(options_.min_probability));
    ParallelFor(static_cast<size_t>(H), 0, 8, [&](size_t y0, size_t y1) {
      for (int y = static_cast<int>(y0); y < static_cast<int>(y1); ++y) {
        const float* drow = depth.row(y);
        for (int x = 0; x < W; ++x) {
          const float d = drow[x];
          if (!(d >= dmin && d <= dmax)) continue;
          const size_t p = static_cast<size_t>(y) * W + x;
          if (per_w) {
            uint16_t wt, ws;
            PixelWeightUnits(options_, d, wd_img ? wd_img[p] : 1.0, wc_img ? wc_img[p] : 1.0, &wt, &ws);
            im.pixel_w[p] = wt;
            if (per_sw) im.pixel_sw[p] = ws;
          }
          if (!(use_scores && bayes)) continue;
          const float* q = sem.scores->data.data() + p * C;
          const float inv = 1.0f / ClassSum(q, C);
          float* lp = im.log_probs.data() + p * C;
          for (int c = 0; c < C; ++c)
            lp[c] = q[c] * inv > options_.min_probability ? std::log(q[c] * inv) : logmin;
        }
      }
    });
  }
}

void TsdfIntegrator::UpdateBlocks(const Frame& f, int32_t first_new_slot, TsdfMap* map, IntegrateStats* out) {
  const DepthImage& depth = f.depth;
  const PinholeCamera& camera = f.camera;
  const SemanticFrame& sem = f.sem;
  const double vs = f.vs;
  const int W = f.W, H = f.H, C = f.C;
  const float dmin = f.dmin, dmax = f.dmax, trunc = f.trunc;
  const bool use_scores = f.use_scores, use_labels = f.use_labels, bayes = f.bayes, per_w = f.per_pixel_w,
             per_sw = f.per_pixel_sw, vector_path = f.vector_path;
  const int8_t* label_lut = f.label_lut;
  const uint8_t* lab = f.lab;
  const Rigid3d& pose = f.pose;
  Impl& im = *impl_;
  IntegrateStats& stats = *out;
  // ---- Voxel update, parallel over touched blocks.
  Stopwatch update_watch;
  const Eigen::Matrix3d Rcw = pose.R();
  const Eigen::Vector3f dx = (Rcw.col(0) * vs).cast<float>(), dy = (Rcw.col(1) * vs).cast<float>(),
                        dz = (Rcw.col(2) * vs).cast<float>();
  const float fx = static_cast<float>(camera.fx), fy = static_cast<float>(camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  const float fW = static_cast<float>(W), fH = static_cast<float>(H);
  const float dist_scale = static_cast<float>(TsdfMap::kDistanceUnitsPerVoxel / vs);
  const float maxw = static_cast<float>(std::floor(options_.max_weight * TsdfMap::kWeightUnits + 0.5));
  const uint16_t const_w = ObservationWeightUnits(options_, 1.0);
  const float log_hit = static_cast<float>(std::log(options_.label_confidence));
  const float log_miss =
      C > 1 ? static_cast<float>(std::log((1 - options_.label_confidence) / (C - 1))) : 0.0f;
  const float* dep = depth.data();
  const float* sc = use_scores ? sem.scores->data.data() : nullptr;
  UpdateParams P;
  P.dx = dx;
  P.dy = dy;
  P.dz = dz;
  P.fx = fx;
  P.fy = fy;
  P.cx = cx;
  P.cy = cy;
  P.fW = fW;
  P.fH = fH;
  P.W = W;
  P.dmin = dmin;
  P.dmax = dmax;
  P.trunc = trunc;
  P.dist_scale = dist_scale;
  P.maxw = maxw;
  P.const_w = static_cast<float>(const_w);
  P.depth = dep;
  P.pixel_w = per_w ? im.pixel_w.data() : nullptr;
  P.pixel_sw = per_sw ? im.pixel_sw.data() : nullptr;
  P.C = C;
  P.use_labels = use_labels;
  P.use_scores = use_scores;
  P.bayes = bayes;
  P.label_lut = label_lut;
  P.labels = lab;
  P.scores = sc;
  P.log_probs = use_scores && bayes ? im.log_probs.data() : nullptr;
  P.log_hit = log_hit;
  P.log_miss = log_miss;
  tbb::enumerable_thread_specific<UpdateLocal> upd_locals;
  // The class count is a compile-time constant for the default 9 classes (unrolled loops).
  auto update_all = [&](auto class_count) {
    constexpr int kC = decltype(class_count)::value;
    ParallelFor(im.touched.size(), 0, 2, [&](size_t t0, size_t t1) {
      UpdateLocal& U = upd_locals.local();
      for (size_t ti = t0; ti < t1; ++ti) {
        const int32_t slot = im.touched[ti];
        if (slot >= first_new_slot) map->ZeroBlock(slot);
        const Eigen::Vector3d origin_w =
            map->block_index(slot).cast<double>() * (TsdfMap::kBlockSide * vs);
        const Eigen::Vector3f base = (Rcw * origin_w + pose.translation).cast<float>();
        int16_t* dist = map->distance(slot);
        uint16_t* wgt = map->weight(slot);
        uint16_t* semw = map->sem_weight(slot);
        uint8_t* views = map->views(slot);
        uint16_t* scores = C > 0 ? map->scores(slot) : nullptr;
        size_t updated;
#if GEOSEM_INTEGRATE_AVX2
        if (vector_path)
          updated = UpdateBlockAvx2<kC>(P, base, dist, wgt, views, semw, scores);
        else
#endif
          updated = UpdateBlockScalar<kC>(P, base, dist, wgt, views, semw, scores);
        if (updated) map->SetDirty(slot);
        U.voxels += updated;
      }
    });
  };
  if (C == 9)
    update_all(std::integral_constant<int, 9>{});
  else
    update_all(std::integral_constant<int, 0>{});
  for (const UpdateLocal& U : upd_locals) stats.voxels_updated += U.voxels;
  stats.update_ms = update_watch.ElapsedMs();
}

}  // namespace geosem
