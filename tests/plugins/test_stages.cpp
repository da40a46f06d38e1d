// Stages used only by the framework's own tests (built into tests/plugins, not installed).
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;

// A meeting point for stages that must run at the same time (the parallel runner's test): a call
// waits until `parties` calls of the same group and frame have arrived, or gives up after the
// timeout. Under serial execution the first to arrive always gives up.
bool meet(const std::string& group, long long sequence, int parties, int timeout_ms) {
  static std::mutex mutex;
  static std::condition_variable arrived_cv;
  static std::map<std::pair<std::string, long long>, int> arrived;
  std::unique_lock<std::mutex> lock(mutex);
  const auto key = std::make_pair(group, sequence);
  ++arrived[key];
  arrived_cv.notify_all();
  return arrived_cv.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return arrived[key] >= parties; });
}

std::vector<ParamSpec> meetingParams(std::vector<ParamSpec> params) {
  params.push_back(ParamSpec::integer("meet_parties", 0, "stages", "wait for this many stages of meet_group on each frame (0 = off)").range(0, 16));
  params.push_back(ParamSpec::text("meet_group", "", "name of the meeting"));
  params.push_back(ParamSpec::integer("meet_timeout_ms", 5000, "ms", "give up waiting after this long").range(1, 60000));
  return params;
}

struct Meeting {
  int parties = 0, timeout_ms = 5000;
  std::string group;
  void configure(const Params& p) {
    parties = static_cast<int>(p.getInt("meet_parties"));
    group = p.getString("meet_group");
    timeout_ms = static_cast<int>(p.getInt("meet_timeout_ms"));
  }
  Status attend(long long sequence) const {
    if (parties == 0 || meet(group, sequence, parties, timeout_ms)) return Status::ok();
    return Status::error("the other stages of meeting '" + group + "' did not arrive: not run at the same time");
  }
};

/// Emits `frames` small frames at 10 Hz; can fail or throw on chosen frames.
class CounterSource final : public SourceStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kSource, "safeland.source.test_counter", "test frames",
                                    {ParamSpec::integer("frames", 5, "frames", "how many frames").range(0, 2000000000),
                                     ParamSpec::integer("fail_at", -1, "frames", "frame index that fails"),
                                     ParamSpec::real("altitude_m", 10.0, "m", "altitude").range(0.1, 500),
                                     ParamSpec::text("pattern", "textured", "image content").oneOf({"textured", "black", "white"}),
                                     ParamSpec::boolean("nan_depth", false, "attach a depth image with no usable pixel"),
                                     ParamSpec::integer("not_ready_each", 0, "reads", "say \"no frame yet\" this many times before each frame").range(0, 1000),
                                     ParamSpec::integer("not_ready_from", -1, "frames", "from this frame index on, only \"no frame yet\"; -1 = never"),
                                     ParamSpec::real("capture_age_s", -1.0, "s", "stamp capture_steady_s this long before the read; -1 = no capture time").atLeast(-1),
                                     ParamSpec::real("configure_s", 0.0, "s", "spend this long in configure (a slow load)").range(0, 60),
                                     ParamSpec::path("configure_started_file", "", "created when configure starts (so a test knows the load is under way)")});
  }
  Status configure(const Params& p) override {
    if (const std::string started = p.getString("configure_started_file"); !started.empty()) std::ofstream(started) << "configuring\n";
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(p.getDouble("configure_s"));
    while (std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    frames_ = p.getInt("frames");
    fail_at_ = p.getInt("fail_at");
    altitude_m_ = p.getDouble("altitude_m");
    const std::string& pattern = p.getString("pattern");
    image_ = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(pattern == "white" ? 255 : 0));
    if (pattern == "textured") cv::RNG(3).fill(image_, cv::RNG::UNIFORM, 40, 200);
    if (p.getBool("nan_depth")) depth_ = cv::Mat(8, 8, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
    not_ready_each_ = p.getInt("not_ready_each");
    not_ready_from_ = p.getInt("not_ready_from");
    capture_age_s_ = p.getDouble("capture_age_s");
    return Status::ok();
  }
  void reset() override { next_ = 0; waited_ = 0; }
  Status read(Frame& frame, GroundTruth&) override {
    if (next_ >= frames_) return Status::endOfStream();
    if (not_ready_from_ >= 0 && next_ >= not_ready_from_) return Status::notReady("test camera stalled");
    if (waited_ < not_ready_each_) {
      ++waited_;
      return Status::notReady("test camera: no frame yet");
    }
    waited_ = 0;
    const long long index = next_++;
    if (capture_age_s_ >= 0)
      frame.capture_steady_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count() - capture_age_s_;
    if (index == fail_at_) return Status::error("simulated camera failure");
    frame.sequence = index;
    frame.time_s = 0.1 * index;
    frame.image_bgr = image_;
    frame.depth_m = depth_;
    frame.intrinsics = makeIntrinsics(8, 8, 10.0);
    frame.rangefinder_altitude_m = altitude_m_;
    return Status::ok();
  }
  void applyFeedback(const Decision& decision) override { last_feedback_ = decision.reason; }

 private:
  long long frames_ = 0, fail_at_ = -1, next_ = 0, not_ready_each_ = 0, not_ready_from_ = -1, waited_ = 0;
  double altitude_m_ = 10.0, capture_age_s_ = -1.0;
  cv::Mat image_, depth_;
  std::string last_feedback_;
};

/// One zone per frame; throws or fails on chosen frames.
class ConstantDetector final : public DetectorStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kDetector, "safeland.detector.test_constant", "one fixed zone",
        meetingParams({ParamSpec::integer("throw_at", -1, "frames", "frame sequence on which detect() throws"),
                       ParamSpec::integer("fail_at", -1, "frames", "frame sequence on which detect() returns an error"),
                       ParamSpec::real("radius_px", 2.0, "px", "zone radius").range(0, 1000),
                       ParamSpec::text("mode", "fast", "a choice parameter").oneOf({"fast", "exact"})}));
  }
  Status configure(const Params& p) override {
    meeting_.configure(p);
    throw_at_ = p.getInt("throw_at");
    fail_at_ = p.getInt("fail_at");
    radius_px_ = p.getDouble("radius_px");
    return Status::ok();
  }
  Status detect(const Frame& frame, ZoneList& zones) override {
    if (frame.sequence == throw_at_) throw std::runtime_error("detector exploded");
    if (frame.sequence == fail_at_) return Status::error("detector failed on purpose");
    if (Status met = meeting_.attend(frame.sequence); !met.isOk()) return met;
    LandingZone zone;
    zone.radius_px = radius_px_;
    zone.diameter_m = 2 * radius_px_ * frame.altitudeM() / frame.intrinsics.fx_px;
    zones.push_back(zone);
    return Status::ok();
  }

 private:
  long long throw_at_ = -1, fail_at_ = -1;
  double radius_px_ = 2.0;
  Meeting meeting_;
};

/// No tracks; can be slow (a sleep: wall time without CPU time) or meet other stages.
class EmptyTracker final : public TrackerStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kTracker, "safeland.tracker.test_empty", "no tracks",
        meetingParams({ParamSpec::integer("sleep_ms", 0, "ms", "sleep this long in every track() call").range(0, 10000)}));
  }
  Status configure(const Params& p) override {
    meeting_.configure(p);
    sleep_ms_ = p.getInt("sleep_ms");
    return Status::ok();
  }
  Status track(const Frame& frame, TrackList&) override {
    if (sleep_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms_));
    return meeting_.attend(frame.sequence);
  }

 private:
  long long sleep_ms_ = 0;
  Meeting meeting_;
};

/// A tracker with an extra input, to build graphs with cycles.
class HintedTracker final : public TrackerStage {
 public:
  static StageDescriptor describe() {
    StageDescriptor d = StageDescriptor::forKind(StageKind::kTracker, "safeland.tracker.test_hinted", "extra input", {});
    d.inputs.push_back({"hint", StreamType::kTracks, true, false, "tracks from another tracker"});
    return d;
  }
  Status configure(const Params&) override { return Status::ok(); }
  Status track(const Frame&, TrackList&) override { return Status::ok(); }
};

/// A careless decision stage that always wants to descend: the runner must stop it on bad input.
class EagerDecision final : public DecisionStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDecision, "safeland.decision.test_eager", "always descends", {});
  }
  Status configure(const Params&) override { return Status::ok(); }
  Status decide(const DecisionInputs& in, Decision& d) override {
    d.state = MissionState::kDescend;
    d.reason = in.zones ? "descending onto zone" : "descending without zones";
    return Status::ok();
  }
};

/// A frame filter: the image at half brightness, in a buffer of its own.
class HalveFilter final : public FrameFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kFrameFilter, "safeland.filter.test_halve", "image at half brightness", {});
  }
  Status configure(const Params&) override { return Status::ok(); }
  Status filter(const Frame& in, Frame& out) override {
    if (in.image_bgr.empty()) return Status::invalidInput("empty image");
    if (!in.intrinsics.isValid()) return Status::invalidInput("invalid intrinsics");
    cv::Mat buffer = std::move(out.image_bgr);  // keep our own buffer across frames
    out = in;
    in.image_bgr.convertTo(buffer, CV_8UC3, 0.5);
    out.image_bgr = buffer;
    return Status::ok();
  }
};

/// A frame filter that reports, as depth, where the previous frame was taken relative to this one
/// (what `safeland detect --previous` must give a pair): pixel (0,0) x, (0,1) y, (0,2) z in metres,
/// (0,3) yaw in degrees, each plus 1000 (depth is positive); every other pixel the current height.
/// No depth on the first frame.
class PairFilter final : public FrameFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kFrameFilter, "safeland.filter.test_pair", "the previous frame's pose as depth", {});
  }
  Status configure(const Params&) override { return Status::ok(); }
  Status filter(const Frame& in, Frame& out) override {
    out = in;
    if (!previous_) {
      previous_ = in.vehicle;
      return Status::ok();
    }
    out.depth_m = cv::Mat(in.image_bgr.size(), CV_32FC1, cv::Scalar(in.vehicle.position_m.z));
    const Vec3 p = previous_->position_m, q = in.vehicle.position_m;
    out.depth_m.at<float>(0, 0) = static_cast<float>(1000.0 + p.x - q.x);
    out.depth_m.at<float>(0, 1) = static_cast<float>(1000.0 + p.y - q.y);
    out.depth_m.at<float>(0, 2) = static_cast<float>(1000.0 + p.z - q.z);
    out.depth_m.at<float>(0, 3) = static_cast<float>(1000.0 + (previous_->yaw_rad - in.vehicle.yaw_rad) * 180.0 / M_PI);
    return Status::ok();
  }

 private:
  std::optional<VehicleState> previous_;
};

/// A zone filter: vetoes zones narrower than min_radius_px, halves the score of the others.
class MinRadiusFilter final : public ZoneFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kZoneFilter, "safeland.filter.test_min_radius", "vetoes narrow zones",
                                    {ParamSpec::real("min_radius_px", 3.0, "px", "narrowest zone kept").range(0, 1e6)});
  }
  Status configure(const Params& p) override {
    min_radius_px_ = p.getDouble("min_radius_px");
    return Status::ok();
  }
  Status filter(const Frame& frame, const ZoneList& in, ZoneList& kept, ZoneList& vetoed) override {
    if (frame.image_bgr.empty()) return Status::invalidInput("empty image");
    if (!frame.intrinsics.isValid()) return Status::invalidInput("invalid intrinsics");
    for (LandingZone zone : in) {
      if (zone.radius_px < min_radius_px_) {
        zone.reason = "narrower than min_radius_px";
        vetoed.push_back(zone);
      } else {
        zone.score *= 0.5;
        zone.reason = "score halved";
        kept.push_back(zone);
      }
    }
    return Status::ok();
  }

 private:
  double min_radius_px_ = 3.0;
};

}  // namespace

SAFELAND_PLUGIN(CounterSource, ConstantDetector, EmptyTracker, HintedTracker, EagerDecision, HalveFilter, PairFilter, MinRadiusFilter)
