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
#include <safeland/params.hpp>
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

struct Meeting {
  int parties = 0, timeout_ms = 5000;
  std::string group;
  Status attend(long long sequence) const {
    if (parties == 0 || meet(group, sequence, parties, timeout_ms)) return Status::ok();
    return Status::error("the other stages of meeting '" + group + "' did not arrive: not run at the same time");
  }
};

// The meeting's parameters, included in the tables of the stages that can meet.
const ParamTable<Meeting>& meetingParams() {
  static const ParamTable<Meeting> table = [] {
    using C = Meeting;
    ParamTable<C> t;
    t.add(&C::parties, "meet_parties", "stages", "wait for this many stages of meet_group on each frame (0 = off)").range(0, 16);
    t.add(&C::group, "meet_group", "", "name of the meeting");
    t.add(&C::timeout_ms, "meet_timeout_ms", "ms", "give up waiting after this long").range(1, 60000);
    return t;
  }();
  return table;
}

/// Emits `frames` small frames at 10 Hz; can fail or throw on chosen frames.
class CounterSource final : public SourceStage {
  enum class Pattern { kTextured, kBlack, kWhite };
  struct Config {
    long long frames = 5;
    std::optional<long long> fail_at;
    double altitude_m = 10.0;
    Pattern pattern = Pattern::kTextured;
    bool nan_depth = false;
    long long not_ready_each = 0;
    std::optional<long long> not_ready_from;
    std::optional<double> capture_age_s;
    double configure_s = 0.0;
    std::string configure_started_file;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      using C = Config;
      ParamTable<C> t;
      t.add(&C::frames, "frames", "frames", "how many frames").range(0, 2000000000);
      t.optional(&C::fail_at, "fail_at", -1, "frames", "frame index that fails; unset = none").atLeast(0);
      t.add(&C::altitude_m, "altitude_m", "m", "altitude").range(0.1, 500);
      t.choice(&C::pattern, "pattern", {{"textured", Pattern::kTextured}, {"black", Pattern::kBlack}, {"white", Pattern::kWhite}},
               "image content");
      t.add(&C::nan_depth, "nan_depth", "", "attach a depth image with no usable pixel");
      t.add(&C::not_ready_each, "not_ready_each", "reads", "say \"no frame yet\" this many times before each frame").range(0, 1000);
      t.optional(&C::not_ready_from, "not_ready_from", -1, "frames", "from this frame index on, only \"no frame yet\"; unset = never").atLeast(0);
      t.optional(&C::capture_age_s, "capture_age_s", -1, "s", "stamp capture_steady_s this long before the read; unset = no capture time").atLeast(0);
      t.add(&C::configure_s, "configure_s", "s", "spend this long in configure (a slow load)").range(0, 60);
      t.path(&C::configure_started_file, "configure_started_file", "created when configure starts (so a test knows the load is under way)");
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kSource, "safeland.source.test_counter", "test frames", params().specs());
  }
  Status configure(const Params& p) override {
    config_ = params().read(p);
    if (!config_.configure_started_file.empty()) std::ofstream(config_.configure_started_file) << "configuring\n";
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(config_.configure_s);
    while (std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    image_ = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(config_.pattern == Pattern::kWhite ? 255 : 0));
    if (config_.pattern == Pattern::kTextured) cv::RNG(3).fill(image_, cv::RNG::UNIFORM, 40, 200);
    depth_ = config_.nan_depth ? cv::Mat(8, 8, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN())) : cv::Mat();
    return Status::ok();
  }
  void reset() override { next_ = 0; waited_ = 0; }
  Status read(Frame& frame, GroundTruth&) override {
    if (next_ >= config_.frames) return Status::endOfStream();
    if (config_.not_ready_from && next_ >= *config_.not_ready_from) return Status::notReady("test camera stalled");
    if (waited_ < config_.not_ready_each) {
      ++waited_;
      return Status::notReady("test camera: no frame yet");
    }
    waited_ = 0;
    const long long index = next_++;
    if (config_.capture_age_s)
      frame.capture_steady_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count() - *config_.capture_age_s;
    if (index == config_.fail_at) return Status::error("simulated camera failure");
    frame.sequence = index;
    frame.time_s = 0.1 * index;
    frame.image_bgr = image_;
    frame.depth_m = depth_;
    frame.intrinsics = makeIntrinsics(8, 8, 10.0);
    frame.rangefinder_altitude_m = config_.altitude_m;
    return Status::ok();
  }
  void applyFeedback(const Decision& decision) override { last_feedback_ = decision.reason; }

 private:
  Config config_;
  long long next_ = 0, waited_ = 0;
  cv::Mat image_, depth_;
  std::string last_feedback_;
};

/// One zone per frame; throws or fails on chosen frames.
class ConstantDetector final : public DetectorStage {
  struct Config {
    std::optional<long long> throw_at, fail_at;
    double radius_px = 2.0;
    std::string mode = "fast";
    Meeting meeting;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      using C = Config;
      ParamTable<C> t;
      t.optional(&C::throw_at, "throw_at", -1, "frames", "frame sequence on which detect() throws; unset = none");
      t.optional(&C::fail_at, "fail_at", -1, "frames", "frame sequence on which detect() returns an error; unset = none");
      t.add(&C::radius_px, "radius_px", "px", "zone radius").range(0, 1000);
      t.add(&C::mode, "mode", "", "a choice parameter").oneOf({"fast", "exact"});
      t.include(&C::meeting, meetingParams());
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDetector, "safeland.detector.test_constant", "one fixed zone", params().specs());
  }
  Status configure(const Params& p) override {
    config_ = params().read(p);
    return Status::ok();
  }
  Status detect(const Frame& frame, ZoneList& zones) override {
    if (frame.sequence == config_.throw_at) throw std::runtime_error("detector exploded");
    if (frame.sequence == config_.fail_at) return Status::error("detector failed on purpose");
    if (Status met = config_.meeting.attend(frame.sequence); !met.isOk()) return met;
    LandingZone zone;
    zone.radius_px = config_.radius_px;
    zone.diameter_m = 2 * config_.radius_px * frame.altitudeM() / frame.intrinsics.fx_px;
    zones.push_back(zone);
    return Status::ok();
  }

 private:
  Config config_;
};

/// No tracks; can be slow (a sleep: wall time without CPU time) or meet other stages.
class EmptyTracker final : public TrackerStage {
  struct Config {
    long long sleep_ms = 0;
    Meeting meeting;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      ParamTable<Config> t;
      t.add(&Config::sleep_ms, "sleep_ms", "ms", "sleep this long in every track() call").range(0, 10000);
      t.include(&Config::meeting, meetingParams());
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kTracker, "safeland.tracker.test_empty", "no tracks", params().specs());
  }
  Status configure(const Params& p) override {
    config_ = params().read(p);
    return Status::ok();
  }
  Status track(const Frame& frame, TrackList&) override {
    if (config_.sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(config_.sleep_ms));
    return config_.meeting.attend(frame.sequence);
  }

 private:
  Config config_;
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
  struct Config {
    double min_radius_px = 3.0;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      ParamTable<Config> t;
      t.add(&Config::min_radius_px, "min_radius_px", "px", "narrowest zone kept").range(0, 1e6);
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kZoneFilter, "safeland.filter.test_min_radius", "vetoes narrow zones", params().specs());
  }
  Status configure(const Params& p) override {
    min_radius_px_ = params().read(p).min_radius_px;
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
