// The ground mosaic's road markings, counted (sim_scene's renderer linked in directly: the work a
// build does is not visible through the plugin's interface).
#include <cmath>
#include <cstddef>

#include <gtest/gtest.h>

#include "../src/renderer.hpp"
#include "../src/scenario.hpp"

namespace {

using safeland::sim::GroundMosaic;
using safeland::sim::Road;
using safeland::sim::Scenario;

constexpr double kFuzzBudgetPx = 65536.0;  // scenario_fuzz's mosaic budget

// `count` straight roads with markings (as scenario_fuzz's seed: the same road each time), corner to
// corner of +-100 km (the largest ground allowed), on a ground of +-half_extent_m.
Scenario longRoads(int count, double half_extent_m, double m_per_px) {
  Scenario s;
  for (int i = 0; i < 4; ++i) s.extent_m[i] = i < 2 ? -half_extent_m : half_extent_m;
  s.ground_m_per_px = m_per_px;
  Road r;
  r.points_m = {{-1e5, -1e5}, {1e5, 1e5}};
  s.roads.assign(count, r);
  return s;
}

// The bound the renderer promises per segment: half its length inside the mosaic (and the dashes'
// margin of 3 px at 1 px thickness), in pixels, plus two.
double dashBound(const GroundMosaic& m, std::size_t segments) {
  const cv::Mat& level0 = m.level(0);
  return segments * (std::hypot(level0.cols + 6.0, level0.rows + 6.0) / 2.0 + 2.0);
}

}  // namespace

// scenario_fuzz's slow input: 600 roads across the +-100 km ground, whose mosaic pixel is 781 m at
// the fuzz budget. Dashes every 6 m were 47 140 cv::line calls per road here, 28 million in all (the
// fuzz input's 200 km roads: 20 million, 17.8 s); a 3 m dash is far below such a pixel: none is drawn.
TEST(SimSceneMosaic, ManyLongRoadsOnACoarseMosaicDrawNoSubPixelDashes) {
  const Scenario s = longRoads(600, 1e5, 0.025);
  GroundMosaic m;
  ASSERT_TRUE(m.build(s, 1, s.ground_m_per_px, 0.0, kFuzzBudgetPx).isOk());
  EXPECT_GT(m.metresPerPixel(), 700.0);
  EXPECT_EQ(m.dashesDrawn(), 0u);
}

// Just below the threshold (2.9 m pixels, dashes of about one pixel) the dashes are drawn, and their
// number is bounded by the mosaic's size in pixels, not by the roads' 283 km each.
TEST(SimSceneMosaic, DashesJustAboveAPixelAreBoundedByTheMosaicsPixels) {
  const Scenario s = longRoads(600, 360.0, 2.9);
  GroundMosaic m;
  ASSERT_TRUE(m.build(s, 1, s.ground_m_per_px, 0.0, kFuzzBudgetPx).isOk());
  ASSERT_DOUBLE_EQ(m.metresPerPixel(), 2.9);
  // Each road crosses the mosaic and its 3 px margin on the diagonal: one dash per 6 m of it.
  const double side_m = (m.level(0).cols + 6) * 2.9;
  EXPECT_NEAR(m.dashesDrawn() / 600.0, std::sqrt(2.0) * side_m / 6.0, 1.5);
  EXPECT_LE(static_cast<double>(m.dashesDrawn()), dashBound(m, 600));
  // At 3.1 m pixels a dash is below a pixel: none.
  const Scenario coarser = longRoads(600, 360.0, 3.1);
  ASSERT_TRUE(m.build(coarser, 1, coarser.ground_m_per_px, 0.0, kFuzzBudgetPx).isOk());
  EXPECT_EQ(m.dashesDrawn(), 0u);
}

// At the shipped scenes' resolution every dash is drawn: a 40 m road has dashes at 0, 6, ..., 36 m.
TEST(SimSceneMosaic, AtAFineMosaicEveryDashIsDrawn) {
  Scenario s;
  for (int i = 0; i < 4; ++i) s.extent_m[i] = i < 2 ? -25.0 : 25.0;
  Road r;
  r.points_m = {{-20, 0}, {20, 0}};
  s.roads.push_back(r);
  GroundMosaic m;
  ASSERT_TRUE(m.build(s, 1, 0.05, 0.0).isOk());
  EXPECT_EQ(m.dashesDrawn(), 7u);
}
