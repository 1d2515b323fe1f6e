#include "geosem/core/depth_fill.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace geosem {

namespace {
inline bool ValidDepth(float d) { return std::isfinite(d) && d > 0; }
}  // namespace

DepthImage FillHolesBackground(const DepthImage& pred) {
  const int w = pred.width(), h = pred.height();
  DepthImage out(w, h, 0.0f);
  std::vector<char> row_valid(h, 0);
  // 1. Rows.
  for (int y = 0; y < h; ++y) {
    const float* in = pred.row(y);
    float* o = out.row(y);
    int first = -1, last = -1;
    for (int x = 0; x < w; ++x) {
      if (!ValidDepth(in[x])) continue;
      o[x] = in[x];
      if (first < 0) {
        first = x;
      } else if (last + 1 < x) {
        const float fill = std::max(in[last], in[x]);  // interior run (last, x): the farther side
        for (int u = last + 1; u < x; ++u) o[u] = fill;
      }
      last = x;
    }
    if (first < 0) continue;
    for (int u = 0; u < first; ++u) o[u] = in[first];    // run touching the left border
    for (int u = last + 1; u < w; ++u) o[u] = in[last];  // run touching the right border
    row_valid[y] = 1;
  }
  // 2. Rows without a valid pixel: the nearest valid row, the larger depth on a tie.
  std::vector<int> next_valid(h + 1, -1);  // first valid row >= y, -1 if none
  for (int y = h - 1; y >= 0; --y) next_valid[y] = row_valid[y] ? y : next_valid[y + 1];
  if (h == 0 || next_valid[0] < 0) return out;  // no valid pixel anywhere: all 0
  int above = -1;  // last valid row before y
  for (int y = 0; y < h; ++y) {
    if (row_valid[y]) {
      above = y;
      continue;
    }
    const int below = next_valid[y];
    const int da = above < 0 ? h : y - above, db = below < 0 ? h : below - y;
    float* o = out.row(y);
    if (da < db) {
      std::copy(out.row(above), out.row(above) + w, o);
    } else if (db < da) {
      std::copy(out.row(below), out.row(below) + w, o);
    } else {
      const float* a = out.row(above);
      const float* b = out.row(below);
      for (int x = 0; x < w; ++x) o[x] = std::max(a[x], b[x]);
    }
  }
  return out;
}

}  // namespace geosem
