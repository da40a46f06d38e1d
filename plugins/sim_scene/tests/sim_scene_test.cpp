#include <gtest/gtest.h>
#include <safeland/testing/stage_harness.hpp>
TEST(SimScene, Loads) {
  auto src = safeland::testing::StageHarness::create<safeland::SourceStage>("safeland.source.sim_scene", {{"width_px", 64LL}, {"height_px", 48LL}});
  safeland::Frame f; safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(f.image_bgr.cols, 64);
}
