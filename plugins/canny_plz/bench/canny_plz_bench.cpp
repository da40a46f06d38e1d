// Speed of safeland.detector.canny_plz at 1280x720 on one core, against the straightforward OpenCV
// composition of the same method (full-resolution closing = dilate + erode by the cluster disc,
// exact distance transform, repeated global maximum search with re-masking), measured in the same
// run. Before timing, both are run once on each frame and their zones compared (centre and radius
// within 2 px); the program prints the comparison and the speed ratio.
//
//   canny_plz_bench [--benchmark_filter=...]
// Environment: CANNY_PLZ_BENCH_SEED (synthetic scene seed, default 2), CANNY_PLZ_BENCH_VERBOSE=1
// (print both zone lists).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/zone_scene.hpp>

namespace {

struct BenchFrame {
  std::string name;
  safeland::Frame frame;
};

std::vector<BenchFrame>& frames() {
  static std::vector<BenchFrame> f;
  return f;
}

void buildFrames() {
  // 1. A synthetic scene at 20 m (0.02 m/px): cars, buildings, trees on weakly textured ground.
  const char* seed = std::getenv("CANNY_PLZ_BENCH_SEED");
  frames().push_back({"synthetic_20m", safeland::synth::randomScene(seed ? std::atoi(seed) : 2, 20.0).frame()});
  // 2. A real photo (ODM DJI_0061, 120 m) resized to 1280x720 (fx scaled with the width).
  const std::string path = safeland::testing::dataDir() + "/odm_toledo_nadir/DJI_0061.JPG";
  cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  if (!img.empty()) {
    safeland::Frame f;
    cv::resize(img, f.image_bgr, cv::Size(1280, 720), 0, 0, cv::INTER_AREA);
    f.intrinsics = safeland::makeIntrinsics(1280, 720, 1404.2 * 1280.0 / 2400.0);
    f.rangefinder_altitude_m = 119.7;
    frames().push_back({"odm_dji0061_720p", f});
  }
}

struct BaselineZone {
  int x, y;
  double radius;
};

/// The straightforward implementation: closing, exact EDT with the image border as obstacle,
/// 3x3 local maxima as candidates, then repeated cv::minMaxLoc over the candidates, each selected
/// circle re-masking the candidates it covers.
class Baseline {
 public:
  void run(const safeland::Frame& f, double cluster_px, double min_area_m2, std::vector<BaselineZone>& zones) {
    zones.clear();
    cv::cvtColor(f.image_bgr, gray_, cv::COLOR_BGR2GRAY);
    cv::Canny(gray_, edges_, 50, 150);
    const int k = 2 * static_cast<int>(std::lround(cluster_px / 2.0)) + 1;
    cv::morphologyEx(edges_, closed_, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
    cv::copyMakeBorder(closed_, padded_, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(255));
    cv::compare(padded_, 0, free_, cv::CMP_EQ);
    cv::distanceTransform(free_, dt_pad_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    dt_ = dt_pad_(cv::Rect(1, 1, f.image_bgr.cols, f.image_bgr.rows));
    const double mpp = f.altitudeM() / f.intrinsics.fx_px;
    const double r_min = std::max(cluster_px / 2.0, std::sqrt(min_area_m2 / M_PI) / mpp);
    cv::dilate(dt_, dilated_, cv::Mat());
    cv::compare(dt_, dilated_, cand_, cv::CMP_GE);
    cv::compare(dt_, r_min + 0.5, above_, cv::CMP_GE);
    cv::bitwise_and(cand_, above_, cand_);
    for (;;) {
      double max_v = 0.0;
      cv::Point p;
      cv::minMaxLoc(dt_, nullptr, &max_v, nullptr, &p, cand_);
      const double r = max_v - 0.5;
      if (max_v <= 0.0 || r < r_min) break;
      bool overlap = false;
      for (const auto& z : zones)
        if (std::hypot(p.x - z.x, p.y - z.y) < r + z.radius) overlap = true;
      cand_.at<std::uint8_t>(p) = 0;
      if (overlap) continue;
      zones.push_back({p.x, p.y, r});
      cv::circle(cand_, p, static_cast<int>(r), cv::Scalar(0), cv::FILLED);
    }
  }

 private:
  cv::Mat gray_, edges_, closed_, padded_, free_, dt_pad_, dt_, dilated_, cand_, above_;
};

/// The same method as the baseline: no pre-blur (OpenCV's bare Canny), no rescale, no edge guard, every zone. With
/// subpixel = false the zones follow exactly the baseline's definition (integer-pixel distance, radius = distance - 0.5).
std::shared_ptr<safeland::DetectorStage> makeDetector(bool subpixel) {
  return safeland::testing::StageHarness::create<safeland::DetectorStage>(
      "safeland.detector.canny_plz",
      {{"max_zones", 0LL}, {"subpixel", subpixel}, {"blur_ksize_px", 0LL}, {"edge_guard", false}});
}

void BM_CannyPlz(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& f = frames()[state.range(0)];
  auto det = makeDetector(state.range(1) != 0);
  safeland::ZoneList zones;
  for (auto _ : state) {
    zones.clear();
    benchmark::DoNotOptimize(det->detect(f.frame, zones));
  }
  state.SetLabel(f.name + ", " + std::to_string(zones.size()) + " zones");
}

void BM_Baseline(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& f = frames()[state.range(0)];
  Baseline b;
  std::vector<BaselineZone> zones;
  for (auto _ : state) b.run(f.frame, 30.0, 3.0, zones);
  state.SetLabel(f.name + ", " + std::to_string(zones.size()) + " zones");
}

/// The stage with its default parameters (3x3 pre-blur, sub-pixel radius, at most 64 zones).
void BM_CannyPlzDefaults(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& f = frames()[state.range(0)];
  auto det = safeland::testing::StageHarness::create<safeland::DetectorStage>("safeland.detector.canny_plz");
  safeland::ZoneList zones;
  for (auto _ : state) {
    zones.clear();
    benchmark::DoNotOptimize(det->detect(f.frame, zones));
  }
  state.SetLabel(f.name + ", " + std::to_string(zones.size()) + " zones");
}

/// The real-photo settings of README.md (0.35 m/px working resolution, 5x5 pre-blur, 1.5 m margin)
/// on the 720p photo: the 1280x720 frame is processed at about 590x330.
void BM_CannyPlzPhotoProfile(benchmark::State& state) {
  cv::setNumThreads(1);
  if (frames().size() < 2) {
    state.SkipWithError("ODM photo not found");
    return;
  }
  const auto& f = frames()[1];
  auto det = safeland::testing::StageHarness::create<safeland::DetectorStage>(
      "safeland.detector.canny_plz", {{"ground_resolution_m", 0.35}, {"blur_ksize_px", 5LL}, {"margin_m", 1.5}});
  safeland::ZoneList zones;
  for (auto _ : state) {
    zones.clear();
    benchmark::DoNotOptimize(det->detect(f.frame, zones));
  }
  state.SetLabel(f.name + ", " + std::to_string(zones.size()) + " zones");
}

/// The part both share: grayscale conversion and Canny, for reference.
void BM_GrayCannyOnly(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& f = frames()[state.range(0)];
  cv::Mat gray, edges;
  for (auto _ : state) {
    cv::cvtColor(f.frame.image_bgr, gray, cv::COLOR_BGR2GRAY);
    cv::Canny(gray, edges, 50, 150);
    benchmark::DoNotOptimize(edges.data);
  }
  state.SetLabel(f.name);
}

/// Captures the mean real time per benchmark for the ratio printed at the end.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs)
      if (r.run_type == Run::RT_Iteration) {  // every benchmark here reports milliseconds
        times_ms_[r.benchmark_name()] = r.GetAdjustedRealTime();
        cpu_ms_[r.benchmark_name()] = r.GetAdjustedCPUTime();
      }
    ConsoleReporter::ReportRuns(runs);
  }
  std::map<std::string, double> times_ms_, cpu_ms_;
};

int compareZones() {
  cv::setNumThreads(1);
  int mismatches = 0;
  for (const auto& bf : frames()) {
    auto det = makeDetector(false);
    safeland::ZoneList fast;
    det->detect(bf.frame, fast);
    std::vector<BaselineZone> base;
    Baseline b;
    b.run(bf.frame, 30.0, 3.0, base);
    int matched = 0;
    double worst_r = 0.0;
    for (const auto& z : base) {
      const safeland::LandingZone* m = nullptr;
      for (const auto& q : fast)
        if (std::hypot(q.center_px.x - z.x, q.center_px.y - z.y) <= 2.0 && std::abs(q.radius_px - z.radius) <= 2.0) m = &q;
      if (m) {
        ++matched;
        worst_r = std::max(worst_r, std::abs(m->radius_px - z.radius));
      }
    }
    if (std::getenv("CANNY_PLZ_BENCH_VERBOSE")) {
      for (const auto& z : base) std::printf("  baseline %d %d r %.2f\n", z.x, z.y, z.radius);
      for (const auto& q : fast) std::printf("  fast %.2f %.2f r %.2f\n", q.center_px.x, q.center_px.y, q.radius_px);
    }
    mismatches += static_cast<int>(base.size()) - matched + std::max(0, static_cast<int>(fast.size()) - matched);
    std::printf("zones %s: baseline %zu, canny_plz %zu, matched (centre and radius within 2 px) %d, largest radius "
                "difference %.2f px\n",
                bf.name.c_str(), base.size(), fast.size(), matched, worst_r);
  }
  return mismatches;
}

}  // namespace

BENCHMARK(BM_CannyPlz)->ArgsProduct({{0, 1}, {1, 0}})->ArgNames({"frame", "subpixel"})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CannyPlzDefaults)->DenseRange(0, 1)->ArgName("frame")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CannyPlzPhotoProfile)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GrayCannyOnly)->DenseRange(0, 1)->ArgName("frame")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Baseline)->DenseRange(0, 1)->ArgName("frame")->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  buildFrames();
  benchmark::Initialize(&argc, argv);
  const int mismatches = compareZones();
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  for (size_t i = 0; i < frames().size(); ++i) {
    for (int sub = 1; sub >= 0; --sub) {
      const std::string fast = "BM_CannyPlz/frame:" + std::to_string(i) + "/subpixel:" + std::to_string(sub);
      const std::string base = "BM_Baseline/frame:" + std::to_string(i);
      if (!reporter.times_ms_.count(fast) || !reporter.times_ms_.count(base)) continue;
      std::printf("%s (subpixel %d): canny_plz %.2f ms (cpu %.2f), baseline %.2f ms (cpu %.2f), speed-up %.2fx (cpu %.2fx)\n",
                  frames()[i].name.c_str(), sub, reporter.times_ms_[fast], reporter.cpu_ms_[fast], reporter.times_ms_[base],
                  reporter.cpu_ms_[base], reporter.times_ms_[base] / reporter.times_ms_[fast],
                  reporter.cpu_ms_[base] / reporter.cpu_ms_[fast]);
    }
  }
  std::printf("zone mismatches: %d\n", mismatches);
  benchmark::Shutdown();
  return 0;
}
