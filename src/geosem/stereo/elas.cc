// ELAS (Geiger, Roser, Urtasun, ACCV 2010), written from the paper. See elas.h and docs/elas.md.
#include "geosem/stereo/elas.h"

#include <emmintrin.h>
#include <immintrin.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "geosem/core/error.h"
#include "geosem/core/parallel.h"
#include "geosem/core/timing.h"

namespace geosem::stereo {

// ---------------------------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------------------------

ElasOptions ElasOptions::Robotics() {
  ElasOptions o;
  o.disp_min = 0;
  o.disp_max = 255;
  o.support_threshold = 0.85f;
  o.support_texture = 10;
  o.candidate_stepsize = 5;
  o.incon_window_size = 5;
  o.incon_threshold = 5;
  o.incon_min_support = 5;
  o.add_corners = false;
  o.grid_size = 20;
  o.beta = 0.02f;
  o.gamma = 3.0f;
  o.sigma = 1.0f;
  o.sradius = 2;
  o.match_texture = 1;
  o.lr_threshold = 2;
  o.speckle_sim_threshold = 1.0f;
  o.speckle_size = 200;
  o.ipol_gap_width = 3;
  o.filter_median = false;
  o.filter_adaptive_mean = true;
  o.postprocess_only_left = true;
  o.subsampling = false;
  return o;
}

ElasOptions ElasOptions::Middlebury() {
  ElasOptions o;
  o.disp_min = 0;
  o.disp_max = 255;
  o.support_threshold = 0.95f;
  o.support_texture = 10;
  o.candidate_stepsize = 5;
  o.incon_window_size = 5;
  o.incon_threshold = 5;
  o.incon_min_support = 5;
  o.add_corners = true;
  o.grid_size = 20;
  o.beta = 0.02f;
  o.gamma = 5.0f;
  o.sigma = 1.0f;
  o.sradius = 3;
  o.match_texture = 0;
  o.lr_threshold = 2;
  o.speckle_sim_threshold = 1.0f;
  o.speckle_size = 200;
  o.ipol_gap_width = 5000;
  o.filter_median = true;
  o.filter_adaptive_mean = false;
  o.postprocess_only_left = false;
  o.subsampling = false;
  return o;
}

ElasOptions& ElasOptions::SetDisparityCount(int num_disparities) {
  GEOSEM_CHECK(num_disparities >= 1, "ElasOptions: disparity count must be >= 1, got ", num_disparities);
  disp_min = 0;
  disp_max = num_disparities - 1;
  return *this;
}

void ElasOptions::Check() const {
  auto fail = [](const char* field, const auto& value, const char* expected) {
    Fail("ElasOptions.", field, " = ", value, ": expected ", expected);
  };
  if (disp_min < 0) fail("disp_min", disp_min, ">= 0");
  if (disp_max < disp_min) fail("disp_max", disp_max, ">= disp_min");
  if (disp_max > 4095) fail("disp_max", disp_max, "<= 4095");
  if (!(support_threshold > 0.0f && support_threshold <= 1.0f))
    fail("support_threshold", support_threshold, "in (0, 1]");
  if (support_texture < 0) fail("support_texture", support_texture, ">= 0");
  if (candidate_stepsize < 1) fail("candidate_stepsize", candidate_stepsize, ">= 1");
  if (incon_window_size < 0) fail("incon_window_size", incon_window_size, ">= 0");
  if (incon_threshold < 0) fail("incon_threshold", incon_threshold, ">= 0");
  if (incon_min_support < 0) fail("incon_min_support", incon_min_support, ">= 0");
  if (redundant_max_dist < 0) fail("redundant_max_dist", redundant_max_dist, ">= 0");
  if (redundant_threshold < 0) fail("redundant_threshold", redundant_threshold, ">= 0");
  if (grid_size < 1) fail("grid_size", grid_size, ">= 1");
  if (!(beta > 0.0f)) fail("beta", beta, "> 0");
  if (!(gamma > 0.0f)) fail("gamma", gamma, "> 0");
  if (!(sigma > 0.0f)) fail("sigma", sigma, "> 0");
  if (sradius < 0) fail("sradius", sradius, ">= 0");
  if (match_texture < 0) fail("match_texture", match_texture, ">= 0");
  if (lr_threshold < 0) fail("lr_threshold", lr_threshold, ">= 0");
  if (!(speckle_sim_threshold >= 0.0f)) fail("speckle_sim_threshold", speckle_sim_threshold, ">= 0");
  if (speckle_size < 0) fail("speckle_size", speckle_size, ">= 0");
  if (ipol_gap_width < 0) fail("ipol_gap_width", ipol_gap_width, ">= 0");
  if (num_threads < 0) fail("num_threads", num_threads, ">= 0 (0 = all)");
}

std::string ElasOptions::ToString() const {
  std::ostringstream os;
  os << "disp_min = " << disp_min << "\ndisp_max = " << disp_max
     << "\nsupport_threshold = " << support_threshold << "\nsupport_texture = " << support_texture
     << "\ncandidate_stepsize = " << candidate_stepsize << "\nincon_window_size = " << incon_window_size
     << "\nincon_threshold = " << incon_threshold << "\nincon_min_support = " << incon_min_support
     << "\nredundant_max_dist = " << redundant_max_dist << "\nredundant_threshold = " << redundant_threshold
     << "\nadd_corners = " << add_corners << "\ngrid_size = " << grid_size << "\nbeta = " << beta
     << "\ngamma = " << gamma << "\nsigma = " << sigma << "\nsradius = " << sradius
     << "\nmatch_texture = " << match_texture << "\nlr_threshold = " << lr_threshold
     << "\nspeckle_sim_threshold = " << speckle_sim_threshold << "\nspeckle_size = " << speckle_size
     << "\nipol_gap_width = " << ipol_gap_width << "\nfilter_adaptive_mean = " << filter_adaptive_mean
     << "\nfilter_median = " << filter_median << "\npostprocess_only_left = " << postprocess_only_left
     << "\nsubsampling = " << subsampling << "\nnum_threads = " << num_threads << "\n";
  return os.str();
}

// ---------------------------------------------------------------------------------------------
// Internals
// ---------------------------------------------------------------------------------------------
namespace {

constexpr int kDescBytes = 16;
// Offset of the four outer descriptors of the support-matching window (centre and (+-2, +-2)).
constexpr int kSupportOff = 2;

// 16-byte descriptors of one image, row-major, pixel (u, v) at data[(v * w + u) * 16].
struct Descriptors {
  int w = 0, h = 0;
  std::vector<uint8_t> data;
  const uint8_t* at(int u, int v) const {
    return data.data() + (static_cast<size_t>(v) * w + u) * kDescBytes;
  }
  const uint8_t* row(int v) const { return data.data() + static_cast<size_t>(v) * w * kDescBytes; }
};

// Buffers reused between calls on the same thread (no page faults or zero-fills per frame).
struct Workspace {
  Descriptors desc[2];
  std::vector<uint8_t> du[2], dv[2];
  std::vector<float> disp[2];  // raw left / right maps
  std::vector<float> tmp;      // filter scratch
  std::vector<uint8_t> done;   // speckle visited flags
  std::vector<int> stack, seg;
  bool in_use = false;
};

// Grows (never shrinks) a vector to n elements without touching existing storage when big enough.
template <typename T>
void Ensure(std::vector<T>* v, size_t n) {
  if (v->size() < n) v->resize(n);
}

inline int Sad16(const uint8_t* a, const uint8_t* b) {
  const __m128i s = _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a)),
                                 _mm_loadu_si128(reinterpret_cast<const __m128i*>(b)));
  return _mm_cvtsi128_si32(s) + _mm_extract_epi16(s, 4);
}

inline int Texture16(const uint8_t* a) {
  const __m128i s =
      _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a)), _mm_set1_epi8(char(128)));
  return _mm_cvtsi128_si32(s) + _mm_extract_epi16(s, 4);
}

bool HasAvx2() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}

// Descriptor layout: 13 horizontal Sobel responses on a diamond of radius 2 around the pixel and
// 3 vertical responses at (u-1..u+1, v).
constexpr int kDuOff[13][2] = {{0, -2}, {-1, -1}, {0, -1}, {1, -1}, {-2, 0}, {-1, 0}, {0, 0},
                               {1, 0},  {2, 0},   {-1, 1}, {0, 1},  {1, 1},  {0, 2}};
constexpr int kDvOff[3][2] = {{-1, 0}, {0, 0}, {1, 0}};

// Transposes 16 rows of 16 bytes: out[p * 16 + k] = r[k][p].
inline void Transpose16x16(const __m128i* r, uint8_t* out) {
  __m128i a[16], b[16], c[16];
  for (int i = 0; i < 8; ++i) {
    a[2 * i] = _mm_unpacklo_epi8(r[2 * i], r[2 * i + 1]);
    a[2 * i + 1] = _mm_unpackhi_epi8(r[2 * i], r[2 * i + 1]);
  }
  for (int g = 0; g < 4; ++g) {  // rows 4g..4g+3
    const __m128i* x = a + 4 * g;
    b[4 * g + 0] = _mm_unpacklo_epi16(x[0], x[2]);
    b[4 * g + 1] = _mm_unpackhi_epi16(x[0], x[2]);
    b[4 * g + 2] = _mm_unpacklo_epi16(x[1], x[3]);
    b[4 * g + 3] = _mm_unpackhi_epi16(x[1], x[3]);
  }
  for (int g = 0; g < 2; ++g) {  // rows 8g..8g+7
    const __m128i* x = b + 8 * g;
    for (int i = 0; i < 4; ++i) {
      c[8 * g + 2 * i] = _mm_unpacklo_epi32(x[i], x[i + 4]);
      c[8 * g + 2 * i + 1] = _mm_unpackhi_epi32(x[i], x[i + 4]);
    }
  }
  for (int i = 0; i < 8; ++i) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + (2 * i) * 16), _mm_unpacklo_epi64(c[i], c[i + 8]));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + (2 * i + 1) * 16), _mm_unpackhi_epi64(c[i], c[i + 8]));
  }
}

// One descriptor: direct offsets in the interior, clamped coordinates near the borders.
inline void GatherDescriptor(const uint8_t* du, const uint8_t* dv, int w, int h, int u, int v, uint8_t* out) {
  if (v >= 2 && v + 2 < h && u >= 2 && u + 2 < w) {
    const ptrdiff_t c = static_cast<ptrdiff_t>(v) * w + u;
    for (int k = 0; k < 13; ++k) out[k] = du[c + kDuOff[k][1] * w + kDuOff[k][0]];
    for (int k = 0; k < 3; ++k) out[13 + k] = dv[c + kDvOff[k][1] * w + kDvOff[k][0]];
    return;
  }
  for (int k = 0; k < 13; ++k) {
    const int x = std::clamp(u + kDuOff[k][0], 0, w - 1);
    const int y = std::clamp(v + kDuOff[k][1], 0, h - 1);
    out[k] = du[static_cast<size_t>(y) * w + x];
  }
  for (int k = 0; k < 3; ++k) {
    const int x = std::clamp(u + kDvOff[k][0], 0, w - 1);
    const int y = std::clamp(v + kDvOff[k][1], 0, h - 1);
    out[13 + k] = dv[static_cast<size_t>(y) * w + x];
  }
}

// Horizontal and vertical 3x3 Sobel responses / 4 + 128, saturated to uint8 (borders
// replicate), then the descriptor gather (clamped at the borders).
void ComputeDescriptors(const ImageGray& img, std::vector<uint8_t>* du_buf, std::vector<uint8_t>* dv_buf,
                        Descriptors* d) {
  const int w = img.width(), h = img.height();
  const size_t n = static_cast<size_t>(w) * h;
  Ensure(du_buf, n);
  Ensure(dv_buf, n);
  uint8_t* du = du_buf->data();
  uint8_t* dv = dv_buf->data();
  ParallelFor(h, 0, 8, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) {
      const uint8_t* rm = img.row(std::max(v - 1, 0));
      const uint8_t* rc = img.row(v);
      const uint8_t* rp = img.row(std::min(v + 1, h - 1));
      uint8_t* odu = du + static_cast<size_t>(v) * w;
      uint8_t* odv = dv + static_cast<size_t>(v) * w;
      for (int u = 0; u < w; ++u) {
        const int um = std::max(u - 1, 0), up = std::min(u + 1, w - 1);
        const int gx = (rm[up] + 2 * rc[up] + rp[up]) - (rm[um] + 2 * rc[um] + rp[um]);
        const int gy = (rp[um] + 2 * rp[u] + rp[up]) - (rm[um] + 2 * rm[u] + rm[up]);
        odu[u] = static_cast<uint8_t>(std::clamp(gx / 4 + 128, 0, 255));
        odv[u] = static_cast<uint8_t>(std::clamp(gy / 4 + 128, 0, 255));
      }
    }
  });
  d->w = w;
  d->h = h;
  Ensure(&d->data, n * kDescBytes);
  ParallelFor(h, 0, 8, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) {
      uint8_t* out = d->data.data() + static_cast<size_t>(v) * w * kDescBytes;
      const bool inner_row = v >= 2 && v + 2 < h;
      int u = 0;
      if (inner_row) {
        // Scalar up to u = 2, then 16 pixels at a time: 16 row loads (one per descriptor byte)
        // and a 16x16 byte transpose.
        for (; u < 2; ++u, out += kDescBytes) GatherDescriptor(du, dv, w, h, u, v, out);
        const uint8_t* src[16];
        for (int k = 0; k < 13; ++k)
          src[k] = du + static_cast<ptrdiff_t>(v + kDuOff[k][1]) * w + kDuOff[k][0];
        for (int k = 0; k < 3; ++k)
          src[13 + k] = dv + static_cast<ptrdiff_t>(v + kDvOff[k][1]) * w + kDvOff[k][0];
        for (; u + 15 + 2 < w; u += 16, out += 16 * kDescBytes) {
          __m128i r[16];
          for (int k = 0; k < 16; ++k) r[k] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src[k] + u));
          Transpose16x16(r, out);
        }
      }
      for (; u < w; ++u, out += kDescBytes) GatherDescriptor(du, dv, w, h, u, v, out);
    }
  });
}

// Support-window cost: SAD over the descriptors at the centre and the four (+-2, +-2) offsets, so
// the window spans 9x9 pixels. `a` at (ua, v), `b` at (ub, v); all positions must be inside.
inline int SupportCost(const Descriptors& a, int ua, const Descriptors& b, int ub, int v) {
  constexpr int o = kSupportOff;
  return Sad16(a.at(ua, v), b.at(ub, v)) + Sad16(a.at(ua - o, v - o), b.at(ub - o, v - o)) +
         Sad16(a.at(ua + o, v - o), b.at(ub + o, v - o)) + Sad16(a.at(ua - o, v + o), b.at(ub - o, v + o)) +
         Sad16(a.at(ua + o, v + o), b.at(ub + o, v + o));
}

// Costs of disparities dmin..dmax for the support window at (u, v) of `a` against `b` at
// u + sign * d: costs[d - dmin]. Scalar reference and AVX2 version (two disparities per
// instruction); both give identical results (tested through internal::ElasSupportCosts).
void SupportCostsScalar(const Descriptors& a, const Descriptors& b, int u, int v, int sign, int dmin,
                        int dmax, int* costs) {
  for (int d = dmin; d <= dmax; ++d) costs[d - dmin] = SupportCost(a, u, b, u + sign * d, v);
}

#if defined(__x86_64__) || defined(__i386__)
__attribute__((target("avx2"))) void SupportCostsAvx2(const Descriptors& a, const Descriptors& b, int u,
                                                      int v, int sign, int dmin, int dmax, int* costs) {
  constexpr int o = kSupportOff;
  const int offs[5][2] = {{0, 0}, {-o, -o}, {o, -o}, {-o, o}, {o, o}};
  __m256i la[5];
  for (int k = 0; k < 5; ++k) {
    const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.at(u + offs[k][0], v + offs[k][1])));
    la[k] = _mm256_broadcastsi128_si256(x);
  }
  int d = dmin;
  for (; d + 1 <= dmax; d += 2) {
    // Disparities d and d+1 sit at adjacent positions of b; ulow is the lower one.
    const int ulow = sign > 0 ? u + d : u - d - 1;
    __m256i acc = _mm256_setzero_si256();
    for (int k = 0; k < 5; ++k) {
      const uint8_t* p = b.at(ulow + offs[k][0], v + offs[k][1]);
      acc = _mm256_add_epi64(acc,
                             _mm256_sad_epu8(la[k], _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))));
    }
    // 64-bit lanes 0, 1: position ulow; lanes 2, 3: ulow + 1.
    const __m128i lo = _mm256_castsi256_si128(acc), hi = _mm256_extracti128_si256(acc, 1);
    const int c_low = _mm_cvtsi128_si32(lo) + _mm_extract_epi32(lo, 2);
    const int c_high = _mm_cvtsi128_si32(hi) + _mm_extract_epi32(hi, 2);
    costs[d - dmin] = sign > 0 ? c_low : c_high;
    costs[d + 1 - dmin] = sign > 0 ? c_high : c_low;
  }
  for (; d <= dmax; ++d) costs[d - dmin] = SupportCost(a, u, b, u + sign * d, v);
}
#endif

void SupportCosts(const Descriptors& a, const Descriptors& b, int u, int v, int sign, int dmin, int dmax,
                  int* costs) {
#if defined(__x86_64__) || defined(__i386__)
  if (HasAvx2()) return SupportCostsAvx2(a, b, u, v, sign, dmin, dmax, costs);
#endif
  SupportCostsScalar(a, b, u, v, sign, dmin, dmax, costs);
}

// Best disparity of a support window by the uniqueness ratio test, or -1. The second best is the
// lowest cost at least 2 disparities away from the best.
int UniqueBest(const int* costs, int dmin, int dmax, float ratio) {
  const int n = dmax - dmin + 1;
  if (n < 1) return -1;
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (costs[i] < costs[best]) best = i;
  int second = std::numeric_limits<int>::max();
  for (int i = 0; i < best - 1; ++i) second = std::min(second, costs[i]);
  for (int i = best + 2; i < n; ++i) second = std::min(second, costs[i]);
  if (second == std::numeric_limits<int>::max()) return -1;  // too few disparities to judge
  if (!(static_cast<float>(costs[best]) < ratio * static_cast<float>(second))) return -1;
  return best + dmin;
}

// The candidate support points: one entry per grid node (every candidate_stepsize pixels),
// -1 = none.
struct SupportGrid {
  int gw = 0, gh = 0, step = 1;
  std::vector<int16_t> d;
  int16_t& at(int i, int j) { return d[static_cast<size_t>(j) * gw + i]; }
  int16_t at(int i, int j) const { return d[static_cast<size_t>(j) * gw + i]; }
};

SupportGrid MatchSupportGrid(const Descriptors& L, const Descriptors& R, const ElasOptions& o) {
  const int w = L.w, h = L.h, step = o.candidate_stepsize;
  SupportGrid g;
  g.step = step;
  g.gw = (w - 1) / step + 1;
  g.gh = (h - 1) / step + 1;
  g.d.assign(static_cast<size_t>(g.gw) * g.gh, -1);
  const int m = kSupportOff;
  ParallelFor(g.gh, 0, 1, [&](int j0, int j1) {
    std::vector<int> costs(o.disp_max - o.disp_min + 2);
    for (int j = j0; j < j1; ++j) {
      const int v = j * step;
      if (v < m || v >= h - m) continue;
      for (int i = 0; i < g.gw; ++i) {
        const int u = i * step;
        if (u < m || u >= w - m) continue;
        if (Texture16(L.at(u, v)) < o.support_texture) continue;
        // Left to right: the right window at u - d must stay inside.
        const int dmax_l = std::min(o.disp_max, u - m);
        if (dmax_l < o.disp_min) continue;
        SupportCosts(L, R, u, v, -1, o.disp_min, dmax_l, costs.data());
        const int dl = UniqueBest(costs.data(), o.disp_min, dmax_l, o.support_threshold);
        if (dl < 0) continue;
        // Right to left from the matched right pixel.
        const int ur = u - dl;
        if (Texture16(R.at(ur, v)) < o.support_texture) continue;
        const int dmax_r = std::min(o.disp_max, w - 1 - m - ur);
        if (dmax_r < o.disp_min) continue;
        SupportCosts(R, L, ur, v, +1, o.disp_min, dmax_r, costs.data());
        const int dr = UniqueBest(costs.data(), o.disp_min, dmax_r, o.support_threshold);
        if (dr < 0 || std::abs(dr - dl) > o.lr_threshold) continue;
        g.at(i, j) = static_cast<int16_t>(dl);
      }
    }
  });
  return g;
}

// Drops points with fewer than incon_min_support similar neighbours in the window.
void RemoveInconsistent(SupportGrid* g, const ElasOptions& o) {
  const SupportGrid in = *g;
  const int r = o.incon_window_size;
  ParallelFor(g->gh, 0, 1, [&](int j0, int j1) {
    for (int j = j0; j < j1; ++j) {
      for (int i = 0; i < g->gw; ++i) {
        const int d = in.at(i, j);
        if (d < 0) continue;
        int support = 0;
        for (int jj = std::max(0, j - r); jj <= std::min(g->gh - 1, j + r); ++jj)
          for (int ii = std::max(0, i - r); ii <= std::min(g->gw - 1, i + r); ++ii) {
            const int dn = in.at(ii, jj);
            if (dn >= 0 && std::abs(dn - d) <= o.incon_threshold) ++support;
          }
        if (support - 1 < o.incon_min_support) g->at(i, j) = -1;  // -1: the point itself
      }
    }
  });
}

// Drops points that both neighbours along a line (within redundant_max_dist nodes, similar
// disparity) already explain: columns first, then rows; sequential along each line, so a smooth
// chain keeps about every (redundant_max_dist + 1)-th point.
void RemoveRedundant(SupportGrid* g, const ElasOptions& o) {
  const int maxd = o.redundant_max_dist, thr = o.redundant_threshold;
  if (maxd <= 0) return;
  auto similar_within = [&](int i, int j, int di, int dj, int d) {
    for (int k = 1; k <= maxd; ++k) {
      const int ii = i + k * di, jj = j + k * dj;
      if (ii < 0 || jj < 0 || ii >= g->gw || jj >= g->gh) return false;
      const int dn = g->at(ii, jj);
      if (dn >= 0 && std::abs(dn - d) <= thr) return true;
    }
    return false;
  };
  // Each column (then each row) reads and writes only itself: any split gives the same grid.
  ParallelFor(g->gw, 0, 1, [&](int i0, int i1) {
    for (int i = i0; i < i1; ++i)
      for (int j = 0; j < g->gh; ++j) {
        const int d = g->at(i, j);
        if (d < 0) continue;
        if (similar_within(i, j, 0, -1, d) && similar_within(i, j, 0, 1, d)) g->at(i, j) = -1;
      }
  });
  ParallelFor(g->gh, 0, 1, [&](int j0, int j1) {
    for (int j = j0; j < j1; ++j)
      for (int i = 0; i < g->gw; ++i) {
        const int d = g->at(i, j);
        if (d < 0) continue;
        if (similar_within(i, j, -1, 0, d) && similar_within(i, j, 1, 0, d)) g->at(i, j) = -1;
      }
  });
}

std::vector<ElasSupportPoint> GridToPoints(const SupportGrid& g) {
  std::vector<ElasSupportPoint> p;
  for (int j = 0; j < g.gh; ++j)
    for (int i = 0; i < g.gw; ++i)
      if (g.at(i, j) >= 0) p.push_back({i * g.step, j * g.step, g.at(i, j)});
  return p;
}

// Adds the four image corners and points every `spacing` pixels along the image border, each
// with the disparity of the nearest support point (in the same image). The border points make
// the triangulation cover the whole image: OpenCV's Delaunay triangulation (Subdiv2D) can miss
// thin hull triangles between two far-apart corners.
void AddBorderPoints(std::vector<ElasSupportPoint>* pts, int w, int h, int spacing) {
  if (pts->empty()) return;
  std::vector<std::pair<int, int>> border = {{0, 0}, {w - 1, 0}, {0, h - 1}, {w - 1, h - 1}};
  for (int x = spacing; x < w - 1; x += spacing) {
    border.push_back({x, 0});
    border.push_back({x, h - 1});
  }
  for (int y = spacing; y < h - 1; y += spacing) {
    border.push_back({0, y});
    border.push_back({w - 1, y});
  }
  std::vector<ElasSupportPoint> add;
  for (const auto& [bu, bv] : border) {
    long best = std::numeric_limits<long>::max();
    int bd = 0;
    for (const auto& p : *pts) {
      const long du = p.u - bu, dv = p.v - bv;
      const long dist = du * du + dv * dv;
      if (dist < best) {
        best = dist;
        bd = p.d;
      }
    }
    if (best > 0) add.push_back({bu, bv, bd});
  }
  pts->insert(pts->end(), add.begin(), add.end());
}

// Delaunay triangles with their disparity planes d = a u + b v + c, and per image row the
// triangles that touch it (ascending id), so rows can be rasterised independently.
struct Triangulation {
  struct Tri {
    int x[3], y[3];
    long sgn;  // orientation
    float a, b, c;
  };
  int w = 0, h = 0;
  std::vector<Tri> tris;
  std::vector<int> row_offset;  // h + 1
  std::vector<int> row_tris;

  // Triangle id of every pixel of row v (-1 = outside all; a pixel on a shared edge gets the
  // higher id).
  void RasterRow(int v, int* out) const {
    std::fill(out, out + w, -1);
    for (int k = row_offset[v]; k < row_offset[v + 1]; ++k) {
      const int id = row_tris[k];
      const Tri& t = tris[id];
      // x-extent of the triangle on this row from its edges.
      double xmin = 1e30, xmax = -1e30;
      for (int e = 0; e < 3; ++e) {
        const int e2 = (e + 1) % 3;
        const int ya = t.y[e], yb = t.y[e2];
        if ((v < ya && v < yb) || (v > ya && v > yb)) continue;
        if (ya == yb) {
          xmin = std::min({xmin, double(t.x[e]), double(t.x[e2])});
          xmax = std::max({xmax, double(t.x[e]), double(t.x[e2])});
        } else {
          const double x = t.x[e] + double(t.x[e2] - t.x[e]) * (v - ya) / double(yb - ya);
          xmin = std::min(xmin, x);
          xmax = std::max(xmax, x);
        }
      }
      if (xmin > xmax) continue;
      const int u0 = std::max(0, static_cast<int>(std::floor(xmin)) - 1);
      const int u1 = std::min(w - 1, static_cast<int>(std::ceil(xmax)) + 1);
      for (int u = u0; u <= u1; ++u) {
        bool inside = true;
        for (int e = 0; e < 3 && inside; ++e) {
          const int e2 = (e + 1) % 3;
          const long ef = static_cast<long>(t.x[e2] - t.x[e]) * (v - t.y[e]) -
                          static_cast<long>(t.y[e2] - t.y[e]) * (u - t.x[e]);
          if (ef * t.sgn < 0) inside = false;
        }
        if (inside) out[u] = id;
      }
    }
  }
};

// Delaunay triangulation (OpenCV Subdiv2D) of distinct pixels inside the image.
Triangulation Triangulate(const std::vector<ElasSupportPoint>& pts, int w, int h) {
  Triangulation T;
  T.w = w;
  T.h = h;
  T.row_offset.assign(h + 1, 0);
  // Disparity by pixel; a duplicate pixel keeps the first point.
  std::vector<std::pair<long, int>> keyed;
  keyed.reserve(pts.size());
  for (const auto& p : pts) keyed.push_back({static_cast<long>(p.v) * w + p.u, p.d});
  std::stable_sort(keyed.begin(), keyed.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  keyed.erase(std::unique(keyed.begin(), keyed.end(),
                          [](const auto& a, const auto& b) { return a.first == b.first; }),
              keyed.end());
  if (keyed.size() < 3) return T;
  auto disparity_at = [&](int x, int y) {
    const long key = static_cast<long>(y) * w + x;
    auto it = std::lower_bound(keyed.begin(), keyed.end(), std::make_pair(key, INT32_MIN));
    return (it != keyed.end() && it->first == key) ? it->second : -1;
  };
  std::vector<cv::Point2f> cvp;
  cvp.reserve(keyed.size());
  for (const auto& k : keyed)
    cvp.emplace_back(static_cast<float>(k.first % w), static_cast<float>(k.first / w));
  cv::Subdiv2D sub(cv::Rect(0, 0, w, h));
  sub.insert(cvp);
  std::vector<cv::Vec6f> list;
  sub.getTriangleList(list);
  for (const auto& t : list) {
    Triangulation::Tri tri;
    int d[3];
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      tri.x[k] = static_cast<int>(std::lround(t[2 * k]));
      tri.y[k] = static_cast<int>(std::lround(t[2 * k + 1]));
      if (tri.x[k] < 0 || tri.y[k] < 0 || tri.x[k] >= w || tri.y[k] >= h) ok = false;
      if (ok) d[k] = disparity_at(tri.x[k], tri.y[k]);
      if (ok && d[k] < 0) ok = false;
    }
    if (!ok) continue;
    // Plane through the three vertices (Cramer's rule).
    const double ax = tri.x[1] - tri.x[0], ay = tri.y[1] - tri.y[0];
    const double bx = tri.x[2] - tri.x[0], by = tri.y[2] - tri.y[0];
    const double det = ax * by - ay * bx;
    if (std::abs(det) < 0.5) continue;  // integer vertices: |det| >= 1 unless collinear
    const double ad = d[1] - d[0], bd = d[2] - d[0];
    const double pa = (ad * by - bd * ay) / det, pb = (bd * ax - ad * bx) / det;
    tri.a = static_cast<float>(pa);
    tri.b = static_cast<float>(pb);
    tri.c = static_cast<float>(d[0] - pa * tri.x[0] - pb * tri.y[0]);
    tri.sgn = det > 0 ? 1 : -1;
    T.tris.push_back(tri);
  }
  // Row buckets (counting sort keeps ascending ids within a row).
  for (const auto& t : T.tris) {
    const int y0 = std::min({t.y[0], t.y[1], t.y[2]}), y1 = std::max({t.y[0], t.y[1], t.y[2]});
    for (int y = y0; y <= y1; ++y) ++T.row_offset[y + 1];
  }
  for (int y = 0; y < h; ++y) T.row_offset[y + 1] += T.row_offset[y];
  T.row_tris.resize(T.row_offset[h]);
  std::vector<int> fill(T.row_offset.begin(), T.row_offset.end() - 1);
  for (int id = 0; id < static_cast<int>(T.tris.size()); ++id) {
    const auto& t = T.tris[id];
    const int y0 = std::min({t.y[0], t.y[1], t.y[2]}), y1 = std::max({t.y[0], t.y[1], t.y[2]});
    for (int y = y0; y <= y1; ++y) T.row_tris[fill[y]++] = id;
  }
  return T;
}

// Candidate disparities per grid cell: the disparities d-1..d+1 of the support points in the
// cell's 3x3 cell neighbourhood, as a sorted list and as flags.
struct CandidateGrid {
  int cw = 0, ch = 0, size = 1, nd = 0;
  std::vector<int> offset;  // cw*ch + 1
  std::vector<int16_t> disp;
  std::vector<uint8_t> flags;  // cw*ch*nd
  int cell(int u, int v) const { return (v / size) * cw + u / size; }
};

CandidateGrid BuildCandidateGrid(const std::vector<ElasSupportPoint>& pts, int w, int h,
                                 const ElasOptions& o) {
  CandidateGrid g;
  g.size = o.grid_size;
  g.cw = (w - 1) / g.size + 1;
  g.ch = (h - 1) / g.size + 1;
  g.nd = o.disp_max + 1;
  g.flags.assign(static_cast<size_t>(g.cw) * g.ch * g.nd, 0);
  for (const auto& p : pts) {
    const int cx = p.u / g.size, cy = p.v / g.size;
    for (int yy = std::max(0, cy - 1); yy <= std::min(g.ch - 1, cy + 1); ++yy)
      for (int xx = std::max(0, cx - 1); xx <= std::min(g.cw - 1, cx + 1); ++xx) {
        uint8_t* f = g.flags.data() + (static_cast<size_t>(yy) * g.cw + xx) * g.nd;
        for (int d = std::max(o.disp_min, p.d - 1); d <= std::min(o.disp_max, p.d + 1); ++d) f[d] = 1;
      }
  }
  g.offset.resize(static_cast<size_t>(g.cw) * g.ch + 1);
  g.offset[0] = 0;
  for (int c = 0; c < g.cw * g.ch; ++c) {
    const uint8_t* f = g.flags.data() + static_cast<size_t>(c) * g.nd;
    for (int d = o.disp_min; d <= o.disp_max; ++d)
      if (f[d]) g.disp.push_back(static_cast<int16_t>(d));
    g.offset[c + 1] = static_cast<int>(g.disp.size());
  }
  return g;
}

// Prior energy -log(1 + exp(-x^2 / (2 sigma^2)) / gamma) / beta: the paper's
// -log(gamma + exp(...)) shifted by log(gamma) so that far disparities cost 0, in SAD units
// (divided by beta). Tabulated by |x| in 1/16 px.
struct PriorTable {
  static constexpr int kScale = 16;
  // Energy by q = |d * kScale - round(mu * kScale)|; the last entry is 0 and stands for all
  // larger q.
  std::vector<int> e;
  explicit PriorTable(const ElasOptions& o) {
    const int maxq = static_cast<int>(std::ceil((6.0f * o.sigma + o.sradius + 2) * kScale));
    e.resize(maxq + 2, 0);
    for (int q = 0; q <= maxq; ++q) {
      const double x = static_cast<double>(q) / kScale;
      const double p = std::exp(-x * x / (2.0 * o.sigma * o.sigma));
      // Clamped so energies stay far from int overflow for tiny beta.
      const double energy = std::max(-1.0e6, -std::log(1.0 + p / o.gamma) / o.beta);
      e[q] = static_cast<int>(std::lround(energy));
    }
  }
};

// Dense MAP matching of image `a` against `b` (b position = u + sign * d) into out (w*h). With
// stride 2 only even rows and columns are computed (the rest is left for the upsampling).
void DenseMatch(const Descriptors& a, const Descriptors& b, int sign, const Triangulation& T,
                const CandidateGrid& cand, const ElasOptions& o, int stride, float* out) {
  const int w = a.w, h = a.h;
  const PriorTable prior_table(o);
  const int* const prior_e = prior_table.e.data();
  const int prior_last = static_cast<int>(prior_table.e.size()) - 1;
  ParallelFor(h, 0, 4, [&](int r0, int r1) {
    std::vector<int> tri_row(w);
    for (int v = r0; v < r1; ++v) {
      if (v % stride) continue;
      float* orow = out + static_cast<size_t>(v) * w;
      std::fill(orow, orow + w, kInvalidDisparity);
      if (T.tris.empty()) continue;
      T.RasterRow(v, tri_row.data());
      const uint8_t* arow = a.row(v);
      const uint8_t* brow = b.row(v);
      for (int u = 0; u < w; u += stride) {
        const int t = tri_row[u];
        if (t < 0) continue;
        const uint8_t* da = arow + static_cast<size_t>(u) * kDescBytes;
        if (o.match_texture > 0 && Texture16(da) < o.match_texture) continue;
        // Disparities whose b position is inside the image.
        const int dlo = o.disp_min;
        const int dhi = std::min(o.disp_max, sign < 0 ? u : w - 1 - u);
        if (dhi < dlo) continue;
        const auto& tri = T.tris[t];
        const float mu = tri.a * u + tri.b * v + tri.c;
        const int mu16 = static_cast<int>(std::lround(mu * PriorTable::kScale));
        const int c = cand.cell(u, v);
        const uint8_t* cflags = cand.flags.data() + static_cast<size_t>(c) * cand.nd;
        auto energy = [&](int d) {
          return Sad16(da, brow + static_cast<ptrdiff_t>(u + sign * d) * kDescBytes) +
                 prior_e[std::min(std::abs(d * PriorTable::kScale - mu16), prior_last)];
        };
        // Minimum of energy * 4096 + d: the lowest energy, ties to the smaller disparity
        // (disp_max <= 4095), whatever the order the candidates are visited in; branch free.
        int64_t best_key = std::numeric_limits<int64_t>::max();
        auto take = [&](int d, int e) { best_key = std::min(best_key, int64_t{e} * 4096 + d); };
        // Support-point candidates of the cell (sorted ascending, all >= disp_min).
        for (int k = cand.offset[c]; k < cand.offset[c + 1]; ++k) {
          const int d = cand.disp[k];
          if (d > dhi) break;
          take(d, energy(d));
        }
        // Plane +- sradius (those not already among the cell's candidates).
        const int dc = static_cast<int>(std::lround(mu));
        const int wlo = std::max(dlo, dc - o.sradius), whi = std::min(dhi, dc + o.sradius);
        for (int d = wlo; d <= whi; ++d)
          if (!cflags[d]) take(d, energy(d));
        if (best_key == std::numeric_limits<int64_t>::max()) continue;
        const int best = static_cast<int>(((best_key % 4096) + 4096) % 4096);
        const int best_e = static_cast<int>((best_key - best) / 4096);
        float df = static_cast<float>(best);
        // Sub-pixel: parabola through the energies of the best and both neighbours when both are
        // candidates too.
        auto is_candidate = [&](int d) {
          return d >= dlo && d <= dhi && (cflags[d] || (d >= wlo && d <= whi));
        };
        if (is_candidate(best - 1) && is_candidate(best + 1)) {
          const float em = static_cast<float>(energy(best - 1));
          const float ep = static_cast<float>(energy(best + 1));
          const float den = em - 2.0f * static_cast<float>(best_e) + ep;
          if (den > 0.0f) df += std::clamp(0.5f * (em - ep) / den, -0.5f, 0.5f);
        }
        orow[u] = df;
      }
    }
  });
}

// Copies each computed (even, even) pixel into its 2x2 block.
void UpsampleStride2(float* d, int w, int h) {
  for (int v = 0; v < h; ++v) {
    float* row = d + static_cast<size_t>(v) * w;
    const float* src = d + static_cast<size_t>(v & ~1) * w;
    for (int u = 0; u < w; ++u) row[u] = src[u & ~1];
  }
}

// Left-right consistency: keeps a pixel of `a` when the other map at u + sign*round(d) agrees
// within lr_threshold.
void ConsistencyCheck(const float* a, const float* b, int w, int h, int sign, float thr,
                      DisparityImage* out) {
  *out = DisparityImage(w, h, kInvalidDisparity);
  ParallelFor(h, 0, 8, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) {
      const float* ar = a + static_cast<size_t>(v) * w;
      const float* br = b + static_cast<size_t>(v) * w;
      float* orow = out->row(v);
      for (int u = 0; u < w; ++u) {
        const float d = ar[u];
        if (!IsValidDisparity(d)) continue;
        const int ub = u + sign * static_cast<int>(std::lround(d));
        if (ub < 0 || ub >= w) continue;
        const float db = br[ub];
        if (IsValidDisparity(db) && std::abs(d - db) <= thr) orow[u] = d;
      }
    }
  });
}

// Invalidates 4-connected segments (neighbours within sim) smaller than min_size.
void RemoveSmallSegments(DisparityImage* disp, float sim, int min_size, Workspace* ws) {
  if (min_size <= 1) return;
  const int w = disp->width(), h = disp->height();
  float* d = disp->data();
  Ensure(&ws->done, static_cast<size_t>(w) * h);
  uint8_t* done = ws->done.data();
  std::fill(done, done + static_cast<size_t>(w) * h, 0);
  std::vector<int>& seg = ws->seg;
  std::vector<int>& stack = ws->stack;
  for (int s = 0; s < w * h; ++s) {
    if (done[s] || !IsValidDisparity(d[s])) continue;
    seg.clear();
    stack.clear();
    stack.push_back(s);
    done[s] = 1;
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      seg.push_back(p);
      const int x = p % w, y = p / w;
      const float dp = d[p];
      auto visit = [&](int q) {
        if (done[q] || !IsValidDisparity(d[q]) || std::abs(d[q] - dp) > sim) return;
        done[q] = 1;
        stack.push_back(q);
      };
      if (x > 0) visit(p - 1);
      if (x + 1 < w) visit(p + 1);
      if (y > 0) visit(p - w);
      if (y + 1 < h) visit(p + w);
    }
    if (static_cast<int>(seg.size()) < min_size)
      for (const int p : seg) d[p] = kInvalidDisparity;
  }
}

// Fills runs of invalid values of length <= max_gap between valid ends along one line (values at
// base[i * stride], i < n). Ends within 3 px are joined linearly, others with the smaller
// (background) disparity. extend_borders fills leading/trailing runs with the nearest value.
void InterpolateLine(float* base, int n, ptrdiff_t stride, int max_gap, bool extend_borders) {
  int last = -1;
  for (int i = 0; i < n; ++i) {
    const float di = base[i * stride];
    if (!IsValidDisparity(di)) continue;
    if (last < 0) {
      if (extend_borders)
        for (int k = 0; k < i; ++k) base[k * stride] = di;
    } else if (i - last > 1 && i - last - 1 <= max_gap) {
      const float d0 = base[last * stride];
      if (std::abs(di - d0) < 3.0f) {
        for (int k = last + 1; k < i; ++k)
          base[k * stride] = d0 + (di - d0) * static_cast<float>(k - last) / (i - last);
      } else {
        const float m = std::min(d0, di);
        for (int k = last + 1; k < i; ++k) base[k * stride] = m;
      }
    }
    last = i;
  }
  if (extend_borders && last >= 0)
    for (int k = last + 1; k < n; ++k) base[k * stride] = base[last * stride];
}

void GapInterpolation(DisparityImage* disp, int max_gap) {
  if (max_gap <= 0) return;
  const int w = disp->width(), h = disp->height();
  ParallelFor(h, 0, 8, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) InterpolateLine(disp->row(v), w, 1, max_gap, max_gap >= w);
  });
  ParallelFor(w, 0, 16, [&](int c0, int c1) {
    for (int u = c0; u < c1; ++u) InterpolateLine(disp->data() + u, h, w, max_gap, max_gap >= h);
  });
}

// Runs pass(in, out, i, n, stride) for every sample of `disp` along rows (horizontal) or columns,
// reading a copy of the map; rows are visited in order either way so memory access stays
// row-major and rows can be processed in parallel.
template <typename Pass>
void SeparablePass(DisparityImage* disp, std::vector<float>* tmp_buf, bool horizontal, Pass pass) {
  const int w = disp->width(), h = disp->height();
  const size_t n = static_cast<size_t>(w) * h;
  Ensure(tmp_buf, n);
  float* tmp = tmp_buf->data();
  std::copy(disp->data(), disp->data() + n, tmp);
  ParallelFor(h, 0, 8, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) {
      float* out = disp->row(v);
      const float* in_row = tmp + static_cast<size_t>(v) * w;
      for (int u = 0; u < w; ++u) {
        if (!IsValidDisparity(in_row[u])) continue;
        out[u] = horizontal ? pass(in_row, u, w, ptrdiff_t{1}, u, v)
                            : pass(tmp + u, v, h, static_cast<ptrdiff_t>(w), u, v);
      }
    }
  });
}

// Edge-preserving mean: 7-tap passes along rows, then columns, over valid pixels with weight
// max(0, 4 - |d_q - d_p|) / (1 + |I_q - I_p| / 4).
void AdaptiveMean(DisparityImage* disp, const ImageGray& img, Workspace* ws) {
  constexpr int r = 3;
  const int w = img.width();
  for (const bool horizontal : {true, false}) {
    const ptrdiff_t is = horizontal ? 1 : w;
    SeparablePass(disp, &ws->tmp, horizontal,
                  [&](const float* line, int i, int n, ptrdiff_t ds, int u, int v) {
                    const float dp = line[i * ds];
                    const uint8_t* im = img.row(v) + u - i * is;  // intensities of the line
                    const int ip = im[i * is];
                    float sw = 0, sd = 0;
                    for (int j = std::max(0, i - r); j <= std::min(n - 1, i + r); ++j) {
                      const float dq = line[j * ds];
                      if (!IsValidDisparity(dq)) continue;
                      const float wd = 4.0f - std::abs(dq - dp);
                      if (wd <= 0.0f) continue;
                      const float wq = wd / (1.0f + static_cast<float>(std::abs(im[j * is] - ip)) * 0.25f);
                      sw += wq;
                      sd += wq * dq;
                    }
                    return sd / sw;  // sw > 0: the centre itself has weight 4
                  });
  }
}

// Median of 5 values with min/max only (branch free): the median of the middle two of the first
// four and the fifth.
inline float Median5(const float* v) {
  const float a = std::min(v[0], v[1]), b = std::max(v[0], v[1]);
  const float c = std::min(v[2], v[3]), d = std::max(v[2], v[3]);
  const float x = std::max(a, c), y = std::min(b, d), z = v[4];
  return std::max(std::min(x, y), std::min(std::max(x, y), z));
}

// Median (upper middle for even counts) of m <= 5 values, by insertion sort.
inline float SmallMedian(float* v, int m) {
  for (int i = 1; i < m; ++i)
    for (int j = i; j > 0 && v[j - 1] > v[j]; --j) std::swap(v[j - 1], v[j]);
  return v[m / 2];
}

// 5-tap median along rows, then columns, over the valid values of the window, at valid pixels.
void MedianFilter(DisparityImage* disp, Workspace* ws) {
  constexpr int r = 2;
  for (const bool horizontal : {true, false}) {
    SeparablePass(disp, &ws->tmp, horizontal, [&](const float* line, int i, int n, ptrdiff_t ds, int, int) {
      float vals[2 * r + 1];
      int m = 0;
      for (int j = std::max(0, i - r); j <= std::min(n - 1, i + r); ++j) {
        const float dq = line[j * ds];
        if (IsValidDisparity(dq)) vals[m++] = dq;
      }
      return m == 5 ? Median5(vals) : SmallMedian(vals, m);
    });
  }
}

void PostProcess(DisparityImage* disp, const ImageGray& img, const ElasOptions& o, Workspace* ws) {
  if (o.speckle_size > 0) RemoveSmallSegments(disp, o.speckle_sim_threshold, o.speckle_size, ws);
  if (o.ipol_gap_width > 0) GapInterpolation(disp, o.ipol_gap_width);
  if (o.filter_adaptive_mean) AdaptiveMean(disp, img, ws);
  if (o.filter_median) MedianFilter(disp, ws);
}

void CheckInputs(const ImageGray& left, const ImageGray& right, const ElasOptions& o) {
  GEOSEM_CHECK(!left.empty() && !right.empty(), "ElasMatcher: empty image (left ", left.width(), "x",
               left.height(), ", right ", right.width(), "x", right.height(), ")");
  GEOSEM_CHECK(left.SameSize(right), "ElasMatcher: left ", left.width(), "x", left.height(), " and right ",
               right.width(), "x", right.height(), " differ in size");
  GEOSEM_CHECK(left.width() >= 2 * kSupportOff + 3 && left.height() >= 2 * kSupportOff + 3,
               "ElasMatcher: image ", left.width(), "x", left.height(),
               " too small (need >= ", 2 * kSupportOff + 3, " pixels in each direction)");
  GEOSEM_CHECK(o.disp_max < left.width(), "ElasMatcher: disp_max = ", o.disp_max,
               " does not fit the image width ", left.width(), " (expected disp_max < width)");
}

// Descriptors of both images (into ws) and the filtered support points of the left image.
std::vector<ElasSupportPoint> ComputeSparse(const ImageGray& left, const ImageGray& right,
                                            const ElasOptions& o, Workspace* ws) {
  {
    ScopedTimer t("stereo/elas/descriptors");
    tbb::parallel_invoke([&] { ComputeDescriptors(left, &ws->du[0], &ws->dv[0], &ws->desc[0]); },
                         [&] { ComputeDescriptors(right, &ws->du[1], &ws->dv[1], &ws->desc[1]); });
  }
  ScopedTimer t("stereo/elas/support");
  SupportGrid g = MatchSupportGrid(ws->desc[0], ws->desc[1], o);
  RemoveInconsistent(&g, o);
  RemoveRedundant(&g, o);
  return GridToPoints(g);
}

// Runs f(workspace) with this thread's workspace, or a fresh one when it is already in use (a
// nested call from a task stolen while this thread waits).
template <typename F>
void WithWorkspace(F&& f) {
  thread_local Workspace tls;
  if (tls.in_use) {
    Workspace fresh;
    fresh.in_use = true;
    f(&fresh);
    return;
  }
  tls.in_use = true;
  try {
    f(&tls);
  } catch (...) {
    tls.in_use = false;
    throw;
  }
  tls.in_use = false;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// ElasMatcher
// ---------------------------------------------------------------------------------------------

ElasMatcher::ElasMatcher(const ElasOptions& options) : options_(options) { options_.Check(); }

std::vector<ElasSupportPoint> ElasMatcher::SupportPoints(const ImageGray& left,
                                                         const ImageGray& right) const {
  CheckInputs(left, right, options_);
  std::vector<ElasSupportPoint> out;
  WithWorkspace([&](Workspace* ws) {
    RunWithThreadLimit(options_.num_threads, [&] { out = ComputeSparse(left, right, options_, ws); });
  });
  return out;
}

DisparityImage ElasMatcher::Compute(const ImageGray& left, const ImageGray& right) const {
  DisparityImage d;
  ComputeLeftRight(left, right, &d, nullptr);
  return d;
}

void ElasMatcher::ComputeLeftRight(const ImageGray& left, const ImageGray& right, DisparityImage* left_disp,
                                   DisparityImage* right_disp) const {
  const ElasOptions& o = options_;
  CheckInputs(left, right, o);
  ScopedTimer total("stereo/elas");
  WithWorkspace([&](Workspace* ws) {
    RunWithThreadLimit(o.num_threads, [&] {
      const int w = left.width(), h = left.height();
      const std::vector<ElasSupportPoint> support = ComputeSparse(left, right, o, ws);
      Stopwatch dense_watch;
      // Support points in each image's own coordinates.
      std::vector<ElasSupportPoint> pts[2];
      pts[0] = support;
      pts[1].reserve(support.size());
      for (const auto& p : support) pts[1].push_back({p.u - p.d, p.v, p.d});
      if (o.add_corners) {
        const int spacing = 10 * o.candidate_stepsize;
        AddBorderPoints(&pts[0], w, h, spacing);
        AddBorderPoints(&pts[1], w, h, spacing);
      }
      const int stride = o.subsampling ? 2 : 1;
      auto dense = [&](int k) {
        Ensure(&ws->disp[k], static_cast<size_t>(w) * h);
        const Triangulation T = Triangulate(pts[k], w, h);
        const CandidateGrid cand = BuildCandidateGrid(pts[k], w, h, o);
        DenseMatch(ws->desc[k], ws->desc[1 - k], k == 0 ? -1 : +1, T, cand, o, stride, ws->disp[k].data());
        if (stride == 2) UpsampleStride2(ws->disp[k].data(), w, h);
      };
      tbb::parallel_invoke([&] { dense(0); }, [&] { dense(1); });
      Timers::Global().Add("stereo/elas/dense", dense_watch.ElapsedMs());
      ScopedTimer t_post("stereo/elas/postprocess");
      const float thr = static_cast<float>(o.lr_threshold);
      const float* dl = ws->disp[0].data();
      const float* dr = ws->disp[1].data();
      if (left_disp) {
        ConsistencyCheck(dl, dr, w, h, -1, thr, left_disp);
        PostProcess(left_disp, left, o, ws);
      }
      if (right_disp) {
        ConsistencyCheck(dr, dl, w, h, +1, thr, right_disp);
        if (!o.postprocess_only_left) PostProcess(right_disp, right, o, ws);
      }
    });
  });
}

namespace internal {

std::vector<std::vector<int>> ElasSupportCosts(const ImageGray& left, const ImageGray& right,
                                               const std::vector<ElasCostQuery>& queries, bool simd) {
  GEOSEM_CHECK(left.SameSize(right), "ElasSupportCosts: images differ in size");
  Descriptors L, R;
  std::vector<uint8_t> du, dv;
  ComputeDescriptors(left, &du, &dv, &L);
  ComputeDescriptors(right, &du, &dv, &R);
  std::vector<std::vector<int>> out;
  for (const ElasCostQuery& q : queries) {
    GEOSEM_CHECK(q.u >= kSupportOff && q.v >= kSupportOff && q.u + kSupportOff < left.width() &&
                     q.v + kSupportOff < left.height() && q.u - q.dmax - kSupportOff >= 0 && q.dmin >= 0 &&
                     q.dmin <= q.dmax,
                 "ElasSupportCosts: window at (", q.u, ", ", q.v, ") d ", q.dmin, "..", q.dmax,
                 " outside the image");
    std::vector<int> costs(q.dmax - q.dmin + 1);
#if defined(__x86_64__) || defined(__i386__)
    if (simd && HasAvx2())
      SupportCostsAvx2(L, R, q.u, q.v, -1, q.dmin, q.dmax, costs.data());
    else
#endif
      SupportCostsScalar(L, R, q.u, q.v, -1, q.dmin, q.dmax, costs.data());
    out.push_back(std::move(costs));
  }
  return out;
}

bool ElasHasAvx2() { return HasAvx2(); }

}  // namespace internal

std::unique_ptr<StereoMatcher> MakeElasMatcher(const ElasOptions& options) {
  return std::make_unique<ElasMatcher>(options);
}

}  // namespace geosem::stereo
