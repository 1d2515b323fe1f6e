// Depth filters on hand-made depth maps whose answers are known exactly.
#include "geosem/filter/depth_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::filter {
namespace {

// A fronto-parallel wall at 4 m on the left half, a wall at 2 m on the right half.
DepthImage Step(int W = 20, int H = 10, float near = 2.f, float far = 4.f) {
  DepthImage d(W, H, far);
  for (int y = 0; y < H; ++y)
    for (int x = W / 2; x < W; ++x) d(x, y) = near;
  return d;
}

TEST(DepthFilter, NoneKeepsEveryValidPixelAndZeroesInvalidOnes) {
  DepthImage d = Step();
  d(3, 3) = std::numeric_limits<float>::quiet_NaN();
  d(4, 4) = -1.f;
  d(5, 5) = std::numeric_limits<float>::infinity();
  const DepthImage before = d;
  const FilterStats st = FilterDepth(&d, nullptr, DepthFilterOptions::Preset("none"));
  EXPECT_EQ(st.invalid_input, 3u);
  EXPECT_EQ(st.kept, d.size() - 3);
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) {
      const bool bad = (x == 3 && y == 3) || (x == 4 && y == 4) || (x == 5 && y == 5);
      EXPECT_EQ(d(x, y), bad ? 0.f : before(x, y)) << x << "," << y;
    }
}

TEST(DepthFilter, RelativeGradientOfAPlaneIsItsSlopeOverDepth) {
  // d(x) = 3 + 0.01 x: gx = 0.01 everywhere (central or one-sided), g = 0.01 / d.
  DepthImage d(30, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 30; ++x) d(x, y) = 3.f + 0.01f * x;
  const Image<float> g = RelativeDepthGradient(d);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 30; ++x) EXPECT_NEAR(g(x, y), 0.01f / d(x, y), 1e-6f) << x << "," << y;
}

TEST(DepthFilter, GradientRemovesExactlyTheTwoColumnsAtADepthStep) {
  DepthImage d = Step();
  const FilterStats st = FilterDepth(&d, nullptr, DepthFilterOptions::Preset("gradient", 0.05));
  // Columns 9 (4 m, |gx| = 1 m / 4 m = 0.25) and 10 (2 m, 1 m / 2 m = 0.5) are removed; all
  // others have g = 0.
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) {
      const bool edge = x == 9 || x == 10;
      EXPECT_EQ(d(x, y) == 0.f, edge) << x << "," << y;
    }
  EXPECT_EQ(st.removed_gradient, 2u * d.height());
  EXPECT_EQ(st.kept, d.size() - 2u * d.height());
}

TEST(DepthFilter, OneThresholdWorksAtEveryRange) {
  // The same 25 % relative step at 1 m and at 20 m is removed; the same slanted plane (5 degrees
  // from grazing would be tan = 11.4; here a gentle slope of 1 % per pixel) is kept at both.
  for (float z : {1.f, 20.f}) {
    DepthImage d = Step(20, 6, z, 1.25f * z);
    FilterDepth(&d, nullptr, DepthFilterOptions::Preset("gradient", 0.05));
    EXPECT_EQ(d(9, 2), 0.f) << z;
    EXPECT_EQ(d(10, 2), 0.f) << z;
    DepthImage p(20, 6);
    for (int y = 0; y < 6; ++y)
      for (int x = 0; x < 20; ++x) p(x, y) = z * (1.f + 0.01f * x);
    const FilterStats st = FilterDepth(&p, nullptr, DepthFilterOptions::Preset("gradient", 0.05));
    EXPECT_EQ(st.kept, p.size()) << z;
  }
}

TEST(DepthFilter, GradientUsesOneSidedDifferencesNextToHoles) {
  // A hole at column 5: columns 4 and 6 use one-sided differences (0 on a flat wall): kept.
  DepthImage d(12, 3, 3.f);
  for (int y = 0; y < 3; ++y) d(5, y) = 0.f;
  const FilterStats st = FilterDepth(&d, nullptr, DepthFilterOptions::Preset("gradient", 0.05));
  EXPECT_EQ(st.removed_gradient, 0u);
  EXPECT_EQ(st.invalid_input, 3u);
  EXPECT_EQ(d(4, 1), 3.f);
  EXPECT_EQ(d(6, 1), 3.f);
}

TEST(DepthFilter, BackgroundPixelsAreRemovedAndRawIdsAboveNineCountAsBackground) {
  DepthImage d(8, 4, 5.f);
  LabelImage l(8, 4, 1);
  l(0, 0) = ClassTable::kBackground;
  l(1, 0) = 11;  // real 2017 data: Background for the challenge
  l(2, 0) = 0;   // Unknown is not Background
  const FilterStats st = FilterDepth(&d, &l, DepthFilterOptions::Preset("none"));
  EXPECT_EQ(st.removed_background, 2u);
  EXPECT_EQ(d(0, 0), 0.f);
  EXPECT_EQ(d(1, 0), 0.f);
  EXPECT_EQ(d(2, 0), 5.f);
  DepthImage d2(8, 4, 5.f);
  DepthFilterOptions keep = DepthFilterOptions::Preset("none");
  keep.remove_background = false;
  EXPECT_EQ(FilterDepth(&d2, &l, keep).kept, d2.size());
}

TEST(DepthFilter, ErosionGrowsTheRemovedSetByADisc) {
  // One invalid pixel in the middle of a flat wall: radius 2 removes the 12 other pixels of the
  // disc x^2 + y^2 <= 4 around it (13 pixels in all).
  DepthImage d(15, 15, 2.f);
  d(7, 7) = 0.f;
  const FilterStats st = FilterDepth(&d, nullptr, DepthFilterOptions::Preset("erosion", 0.05, 2));
  EXPECT_EQ(st.removed_erosion, 12u);
  for (int y = 0; y < 15; ++y)
    for (int x = 0; x < 15; ++x) {
      const int r2 = (x - 7) * (x - 7) + (y - 7) * (y - 7);
      EXPECT_EQ(d(x, y) == 0.f, r2 <= 4) << x << "," << y;
    }
  // At a depth step, erosion by 1 widens the removed band from 2 to 4 columns.
  DepthImage s = Step();
  FilterDepth(&s, nullptr, DepthFilterOptions::Preset("erosion", 0.05, 1));
  for (int x = 0; x < s.width(); ++x) EXPECT_EQ(s(x, 5) == 0.f, x >= 8 && x <= 11) << x;
}

// Network depth d = 2 m everywhere; raw stereo: a hole at (1, 0), 2.15 m at (2, 0) (7.0 % off
// d, relative to r), 2.25 m at (3, 0) (11.1 %), 1.8 m at (4, 0) (11.1 %), 2.1 m at (5, 0)
// (4.8 %), NaN at (0, 1) (a hole too); every other pixel 2 m.
DepthImage RawBeside() {
  DepthImage r(6, 3, 2.f);
  r(1, 0) = 0.f;
  r(2, 0) = 2.15f;
  r(3, 0) = 2.25f;
  r(4, 0) = 1.8f;
  r(5, 0) = 2.1f;
  r(0, 1) = std::numeric_limits<float>::quiet_NaN();
  return r;
}

TEST(DepthFilter, StereoSupportRemovesExactlyThePixelsWithoutRawDepth) {
  DepthImage d(6, 3, 2.f);
  DepthFilterOptions o = DepthFilterOptions::Preset("none");
  o.require_stereo_support = true;
  const DepthImage raw = RawBeside();
  const FilterStats st = FilterDepth(&d, nullptr, o, &raw);
  EXPECT_EQ(st.removed_unsupported, 2u);
  EXPECT_EQ(st.removed_disagreeing, 0u);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 6; ++x) EXPECT_EQ(d(x, y) == 0.f, (x == 1 && y == 0) || (x == 0 && y == 1)) << x << "," << y;
  // Without a raw depth the step removes nothing.
  DepthImage d2(6, 3, 2.f);
  EXPECT_EQ(FilterDepth(&d2, nullptr, o, nullptr).kept, d2.size());
}

TEST(DepthFilter, StereoAgreementRemovesPixelsFartherThanTheThresholdFromTheRawDepth) {
  const DepthImage raw = RawBeside();
  DepthFilterOptions o = DepthFilterOptions::Preset("none");
  o.max_stereo_disagreement = 0.1;
  // |d - r| / r: 7.0 % and 4.8 % stay, both 11.1 % go; holes are not judged without 2b.
  DepthImage d(6, 3, 2.f);
  FilterStats st = FilterDepth(&d, nullptr, o, &raw);
  EXPECT_EQ(st.removed_disagreeing, 2u);
  EXPECT_EQ(st.removed_unsupported, 0u);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 6; ++x) EXPECT_EQ(d(x, y) == 0.f, y == 0 && (x == 3 || x == 4)) << x << "," << y;
  // A tighter threshold also removes the 7.0 % pixel, keeps the 4.8 % one.
  o.max_stereo_disagreement = 0.06;
  d = DepthImage(6, 3, 2.f);
  st = FilterDepth(&d, nullptr, o, &raw);
  EXPECT_EQ(st.removed_disagreeing, 3u);
  EXPECT_EQ(d(2, 0), 0.f);
  EXPECT_EQ(d(5, 0), 2.f);
  // With 2b as well, the holes go too; each pixel is counted once.
  o.require_stereo_support = true;
  d = DepthImage(6, 3, 2.f);
  st = FilterDepth(&d, nullptr, o, &raw);
  EXPECT_EQ(st.removed_disagreeing, 3u);
  EXPECT_EQ(st.removed_unsupported, 2u);
  EXPECT_EQ(st.kept, d.size() - 5);
  // Removed pixels seed the erosion like the other steps.
  DepthFilterOptions e = DepthFilterOptions::Preset("erosion", 0.05, 1);
  e.max_stereo_disagreement = 0.1;
  DepthImage big(9, 9, 2.f), braw(9, 9, 2.f);
  braw(4, 4) = 3.f;
  st = FilterDepth(&big, nullptr, e, &braw);
  EXPECT_EQ(st.removed_disagreeing, 1u);
  EXPECT_EQ(st.removed_erosion, 4u);
  // Off (0) it removes nothing; out of [0, 1) it is an error.
  o = DepthFilterOptions::Preset("none");
  EXPECT_TRUE(o.IsNoOp(false));
  o.max_stereo_disagreement = 0.1;
  EXPECT_FALSE(o.IsNoOp(false));
  o.max_stereo_disagreement = 1.5;
  EXPECT_THROW(o.Check(), Error);
  o.max_stereo_disagreement = std::nan("");
  EXPECT_THROW(o.Check(), Error);
  // A raw depth of another size is an error naming both sizes.
  o.max_stereo_disagreement = 0.1;
  DepthImage small(3, 3, 2.f);
  d = DepthImage(6, 3, 2.f);
  EXPECT_THROW(FilterDepth(&d, nullptr, o, &small), Error);
}

TEST(DepthFilter, BadOptionsAndSizesAreErrors) {
  DepthImage d(4, 4, 1.f);
  LabelImage l(3, 4, 1);
  EXPECT_THROW(FilterDepth(&d, &l, DepthFilterOptions{}), Error);
  DepthFilterOptions o;
  o.max_relative_gradient = -1;
  EXPECT_THROW(o.Check(), Error);
  o.max_relative_gradient = std::nan("");
  EXPECT_THROW(o.Check(), Error);
  EXPECT_THROW(DepthFilterOptions::Preset("sobel"), Error);
}

}  // namespace
}  // namespace geosem::filter
