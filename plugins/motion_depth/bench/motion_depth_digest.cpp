// Bit-for-bit check of safeland.filter.motion_depth across builds: prints one line per output depth
// frame (case, frame, pixels with depth, FNV-1a hash of the float bytes, NaNs made canonical) for
// fixed inputs: the textured box pair at 15 and 30 m, through a barrel lens, the benchmark's 18-frame
// pass at 1280x720 for each DIS preset, and the simulator's urban flight at 30 m (min_gradient 6 and 2).
// Run it against two plugin builds and diff the outputs (README.md, "Measured"); the log goes to
// stderr (SPDLOG_LEVEL=debug prints every pair's reason):
//   SAFELAND_PLUGIN_PATH=<old build>/plugins build/bin/motion_depth_digest > old.txt
//   SAFELAND_PLUGIN_PATH=build/plugins     build/bin/motion_depth_digest > new.txt && diff old.txt new.txt
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/cfg/env.h>

#include <safeland/testing/stage_harness.hpp>

#include "box_scene.hpp"

namespace {

using namespace safeland;
using safeland::testing::StageHarness;

void print(const std::string& what, int frame, const cv::Mat& depth) {
  std::uint64_t hash = 1469598103934665603ull;
  long long known = 0;
  for (int y = 0; y < depth.rows; ++y) {
    const float* d = depth.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      float v = d[x];
      if (std::isnan(v)) v = std::numeric_limits<float>::quiet_NaN();
      else ++known;
      std::uint32_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      for (int b = 0; b < 4; ++b) hash = (hash ^ ((bits >> (8 * b)) & 0xffu)) * 1099511628211ull;
    }
  }
  std::printf("%s frame %d: %dx%d, %lld with depth, hash %016llx\n", what.c_str(), frame, depth.cols, depth.rows, known,
              static_cast<unsigned long long>(hash));
}

std::shared_ptr<FrameFilterStage> motionDepth(std::map<std::string, ParamValue> params) {
  params.emplace("mode", std::string("replace"));
  return StageHarness::create<FrameFilterStage>("safeland.filter.motion_depth", params);
}

Frame barrel(Frame frame, double f, double k1) {  // as motion_depth_test's lens case
  cv::Mat map_x(frame.image_bgr.size(), CV_32FC1), map_y(frame.image_bgr.size(), CV_32FC1);
  const double cx = frame.intrinsics.cx_px, cy = frame.intrinsics.cy_px;
  for (int v = 0; v < map_x.rows; ++v)
    for (int u = 0; u < map_x.cols; ++u) {
      const double x = (u - cx) / f, y = (v - cy) / f, scale = 1.0 + k1 * (x * x + y * y);
      map_x.at<float>(v, u) = static_cast<float>(cx + x * scale * f), map_y.at<float>(v, u) = static_cast<float>(cy + y * scale * f);
    }
  cv::Mat image;
  cv::remap(frame.image_bgr, image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  frame.image_bgr = image;
  return frame;
}

}  // namespace

int main() {
  spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=debug: each pair's reason (the plugin logs through the same spdlog)
  cv::setNumThreads(1);
  const motion_depth_test::BoxScene scene;
  cv::Mat truth;
  for (const double height_m : {15.0, 30.0})
    for (const char* preset : {"ultrafast", "fast", "medium"}) {
      auto filter = motionDepth({{"flow_preset", std::string(preset)}});
      Frame out;
      filter->filter(scene.view(0, 0, height_m, 400.0, truth), out);
      filter->filter(scene.view(0.07 * height_m, 0, height_m, 400.0, truth), out);
      print(fmt::format("box {} m {}", height_m, preset), 1, out.depth_m);
    }
  for (const long long degree : {2LL, 0LL}) {
    auto filter = motionDepth({{"ground_residual_degree", degree}});
    Frame out;
    filter->filter(barrel(scene.view(0, 0, 15.0, 400.0, truth), 400.0, 0.3), out);
    filter->filter(barrel(scene.view(1.05, 0, 15.0, 400.0, truth), 400.0, 0.3), out);
    print(fmt::format("barrel lens degree {}", degree), 1, out.depth_m);
  }
  for (const char* preset : {"ultrafast", "fast", "medium"}) {
    auto filter = motionDepth({{"flow_preset", std::string(preset)}});
    Frame out;
    for (int i = 0; i <= 18; ++i) {
      filter->filter(scene.view(0.1 * i, 0, 30.0, 800.0, truth, {1280, 720}), out);
      if (i > 0) print(fmt::format("pass 1280x720 {}", preset), i, out.depth_m);
    }
  }
  for (const double min_gradient : {6.0, 2.0}) {
    const std::string set = "drone.control=script;drone.script=[{mode: velocity, velocity_mps: [3, 0, 0]}];objects=[]";
    auto source = StageHarness::create<SourceStage>(
        "safeland.source.sim_scene",
        {{"scenario", std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/urban.yaml"}, {"set", set}, {"start_height_m", 30.0},
         {"depth", 0LL}, {"render_scale", 0.5}, {"fps", 10.0}});
    auto filter = motionDepth({{"min_gradient", min_gradient}});
    Frame frame, out;
    GroundTruth gt;
    for (int i = 0; i < 40; ++i) {
      if (!source->read(frame, gt).isOk()) return 1;
      filter->filter(frame, out);
      print(fmt::format("urban 30 m min_gradient {}", min_gradient), i, out.depth_m);
    }
  }
  return 0;
}
