// safeland.testing.*: fault-injection stages for tests (never installed, never in a user's plugin
// folder; see README.md). Each stage behaves well, and on the frames of its fault window
// [fault_from, fault_from + fault_frames) (counted in frames the stage has seen since configure or
// reset, so a test can place the window from a clean run of the same pipeline) it misbehaves in the
// one way its `fault` parameter names.
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/params.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

/// The fault window every stage shares: `fault` happens on counted frames [from, from + count).
/// Plain values, read by each stage's ParamTable (include); the stage's call counter (an atomic,
/// neither copyable nor a parameter) lives beside it in the stage.
struct FaultWindow {
  std::string fault = "none";
  std::optional<long long> from;  ///< unset: never
  long long count = 10;
  double stall_ms = 200.0;

  bool active(long long frame) const { return fault != "none" && from && frame >= *from && frame < *from + count; }
  void stall() const { std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(stall_ms)); }
  /// The faults every processing stage shares, on a faulty frame: `throw`, `error` (a failed
  /// Status), `stall` (sleep, then go on normally). `who` names the stage in the message.
  Status sharedFault(bool active, const std::string& who) const {
    if (!active) return Status::ok();
    if (fault == "throw") throw std::runtime_error("testing fault: " + who + " throws");
    if (fault == "error") return Status::error("testing fault: " + who + " fails");
    if (fault == "stall") stall();
    return Status::ok();
  }
};

/// The window's parameters for a stage whose faults are `faults` ("none" comes first).
ParamTable<FaultWindow> faultWindowParams(std::vector<std::string> faults) {
  faults.insert(faults.begin(), "none");
  using C = FaultWindow;
  ParamTable<C> t;
  t.add(&C::fault, "fault", "", "what goes wrong on the frames of the window").oneOf(faults);
  t.optional(&C::from, "fault_from", -1, "frames", "first faulty frame (frames this stage has seen, from 0); unset = never").atLeast(0);
  t.add(&C::count, "fault_frames", "frames", "how many consecutive frames are faulty").range(0, 1000000);
  t.add(&C::stall_ms, "stall_ms", "ms", "fault 'stall': the stage sleeps this long, then answers normally (bounded)").range(0, 5000);
  return t;
}

/// Counts a call in progress; `concurrent()` when another call of the same stage was still running.
/// The stage contract (and the watchdog, which leaves a late call running) promise that a stage is
/// never called twice at once; these stages check it.
class CallGuard {
 public:
  explicit CallGuard(std::atomic<int>& calls) : calls_(calls), before_(calls.fetch_add(1)) {}
  ~CallGuard() { calls_.fetch_sub(1); }
  CallGuard(const CallGuard&) = delete;
  CallGuard& operator=(const CallGuard&) = delete;
  bool concurrent() const { return before_ > 0; }

 private:
  std::atomic<int>& calls_;
  int before_;
};
constexpr const char* kCalledTwiceAtOnce = "testing stage called while its previous call was still running (two calls at once)";

// -------------------------------------------------------------------------------------------------
/// A tiny closed-loop drone over textured flat ground: the vehicle follows the fed-back decision's
/// setpoint (velocity, or a P-controlled position), so a decision stage flies a whole mission with
/// it in a few hundred small frames. Faults change what is reported, never the motion itself.
class FaultSource final : public SourceStage {
  struct Config {
    long long frames = 1000;
    double fps = 10.0;
    int width_px = 96, height_px = 72;
    double fx_px = 80.0, start_altitude_m = 20.0, max_speed_mps = 6.0, max_vertical_speed_mps = 3.0, position_gain_per_s = 1.0;
    long long frames_after_touchdown = 5;
    double clock_jump_s = 5.0;
    FaultWindow window;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      using C = Config;
      ParamTable<C> t;
      t.add(&C::frames, "frames", "frames", "frames before the stream ends").range(1, 1000000);
      t.add(&C::fps, "fps", "Hz", "frame rate").range(1, 1000);
      t.add(&C::width_px, "width_px", "px", "image width").range(16, 4096);
      t.add(&C::height_px, "height_px", "px", "image height").range(16, 4096);
      t.add(&C::fx_px, "fx_px", "px", "focal length").range(1, 1e5);
      t.add(&C::start_altitude_m, "start_altitude_m", "m", "starting height above ground").range(0.5, 500);
      t.add(&C::max_speed_mps, "max_speed_mps", "m/s", "horizontal speed limit of the vehicle").range(0.1, 100);
      t.add(&C::max_vertical_speed_mps, "max_vertical_speed_mps", "m/s", "vertical speed limit of the vehicle").range(0.1, 100);
      t.add(&C::position_gain_per_s, "position_gain_per_s", "1/s", "position setpoints: velocity = gain * error").range(0.01, 100);
      t.add(&C::frames_after_touchdown, "frames_after_touchdown", "frames", "frames streamed once on the ground").range(0, 100000);
      t.add(&C::clock_jump_s, "clock_jump_s", "s", "fault 'clock_backwards': the reported time is this much early").range(0, 1e6);
      t.include(&C::window, faultWindowParams({"clock_backwards", "repeat_frame", "drop_rangefinder", "drop_vehicle_state",
                                                "drop_rangefinder_and_vehicle_state", "nan_rangefinder"}));
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kSource, "safeland.testing.source",
                                    "TEST ONLY: closed-loop toy drone whose clock, frames or sensors fail on chosen frames",
                                    params().specs());
  }
  Status configure(const Params& p) override {
    const Config c = params().read(p);
    frames_ = c.frames;
    dt_s_ = 1.0 / c.fps;
    intrinsics_ = makeIntrinsics(c.width_px, c.height_px, c.fx_px);
    start_altitude_m_ = c.start_altitude_m;
    max_speed_mps_ = c.max_speed_mps;
    max_vertical_mps_ = c.max_vertical_speed_mps;
    gain_per_s_ = c.position_gain_per_s;
    frames_after_touchdown_ = c.frames_after_touchdown;
    clock_jump_s_ = c.clock_jump_s;
    window_ = c.window;
    image_.create(intrinsics_.height_px, intrinsics_.width_px, CV_8UC3);
    cv::RNG(7).fill(image_, cv::RNG::UNIFORM, 40, 200);  // texture: no input-check fault
    reset();
    return Status::ok();
  }
  void reset() override {
    next_ = 0;
    position_m_ = {0.0, 0.0, start_altitude_m_};
    velocity_mps_ = {};
    setpoint_ = {};
    down_frames_ = 0;
    have_last_ = false;
  }
  void applyFeedback(const Decision& decision) override { setpoint_ = decision.setpoint; }

  Status read(Frame& frame, GroundTruth& truth) override {
    if (next_ >= frames_ || down_frames_ > frames_after_touchdown_) return Status::endOfStream();
    const long long index = next_++;
    if (index > 0) step();
    if (position_m_.z <= 0.0) ++down_frames_;
    frame.sequence = index;
    frame.time_s = index * dt_s_;
    frame.image_bgr = image_;
    frame.depth_m = cv::Mat();
    frame.intrinsics = intrinsics_;
    frame.vehicle.valid = true;
    frame.vehicle.position_m = position_m_;
    frame.vehicle.velocity_mps = velocity_mps_;
    frame.vehicle.yaw_rad = 0.0;
    frame.rangefinder_altitude_m = position_m_.z;
    truth.valid = true;
    truth.height_m = position_m_.z;
    truth.metres_per_px = std::max(position_m_.z, 0.01) / intrinsics_.fx_px;
    truth.touched_down = position_m_.z <= 0.0;
    truth.touchdown_footprint_free = truth.touched_down;
    if (window_.active(index)) {
      const std::string& f = window_.fault;
      if (f == "clock_backwards") frame.time_s -= clock_jump_s_;
      if (f == "repeat_frame" && have_last_) {
        frame.sequence = last_.sequence;
        frame.time_s = last_.time_s;
        frame.vehicle = last_.vehicle;
        frame.rangefinder_altitude_m = last_.rangefinder_altitude_m;
      }
      if (f == "drop_rangefinder" || f == "drop_rangefinder_and_vehicle_state") frame.rangefinder_altitude_m.reset();
      if (f == "drop_vehicle_state" || f == "drop_rangefinder_and_vehicle_state") frame.vehicle = VehicleState{};
      if (f == "nan_rangefinder") frame.rangefinder_altitude_m = kNaN;
    } else {
      last_.sequence = frame.sequence;
      last_.time_s = frame.time_s;
      last_.vehicle = frame.vehicle;
      last_.rangefinder_altitude_m = frame.rangefinder_altitude_m;
      have_last_ = true;
    }
    return Status::ok();
  }

 private:
  static double clampAbs(double v, double limit) { return std::max(-limit, std::min(limit, v)); }
  void step() {
    Vec3 v{};
    if (setpoint_.mode == SetpointMode::kVelocity) {
      v = setpoint_.velocity_mps;
    } else if (setpoint_.mode == SetpointMode::kPosition) {
      v = {gain_per_s_ * (setpoint_.position_m.x - position_m_.x), gain_per_s_ * (setpoint_.position_m.y - position_m_.y),
           gain_per_s_ * (setpoint_.position_m.z - position_m_.z)};
    }
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) v = {};  // a NaN setpoint: the autopilot holds
    const double horizontal = std::hypot(v.x, v.y);
    if (horizontal > max_speed_mps_) {
      v.x *= max_speed_mps_ / horizontal;
      v.y *= max_speed_mps_ / horizontal;
    }
    v.z = clampAbs(v.z, max_vertical_mps_);
    if (position_m_.z <= 0.0 && v.z < 0.0) v = {};  // on the ground
    position_m_ = {position_m_.x + v.x * dt_s_, position_m_.y + v.y * dt_s_, std::max(0.0, position_m_.z + v.z * dt_s_)};
    velocity_mps_ = v;
  }

  long long frames_ = 0, next_ = 0, frames_after_touchdown_ = 5, down_frames_ = 0;
  double dt_s_ = 0.1, start_altitude_m_ = 20.0, max_speed_mps_ = 6.0, max_vertical_mps_ = 3.0, gain_per_s_ = 1.0,
         clock_jump_s_ = 5.0;
  CameraIntrinsics intrinsics_;
  cv::Mat image_;
  Vec3 position_m_, velocity_mps_;
  Setpoint setpoint_;
  FaultWindow window_;
  struct Last {
    std::int64_t sequence = 0;
    double time_s = 0.0;
    VehicleState vehicle;
    std::optional<double> rangefinder_altitude_m;
  } last_;
  bool have_last_ = false;
};

// -------------------------------------------------------------------------------------------------
/// One round landing zone fixed on the ground (zone_x_m, zone_y_m), reported while its centre is in
/// view (nadir camera, the frame's vehicle position and yaw, height from Frame::altitudeM()).
class FaultDetector final : public DetectorStage {
  struct Config {
    double zone_x_m = 8.0, zone_y_m = 5.0, zone_diameter_m = 12.0;
    FaultWindow window;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      using C = Config;
      ParamTable<C> t;
      t.add(&C::zone_x_m, "zone_x_m", "m", "ground x of the zone centre");
      t.add(&C::zone_y_m, "zone_y_m", "m", "ground y of the zone centre");
      t.add(&C::zone_diameter_m, "zone_diameter_m", "m", "zone diameter").range(0.1, 1000);
      t.include(&C::window, faultWindowParams({"throw", "error", "stall", "nan", "out_of_image"}));
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDetector, "safeland.testing.detector",
                                    "TEST ONLY: one fixed zone; throws, fails, stalls, or gives NaN or out-of-image zones on chosen frames",
                                    params().specs());
  }
  Status configure(const Params& p) override {
    const Config c = params().read(p);
    zone_m_ = {c.zone_x_m, c.zone_y_m};
    diameter_m_ = c.zone_diameter_m;
    window_ = c.window;
    seen_ = 0;
    return Status::ok();
  }
  void reset() override { seen_ = 0; }
  Status detect(const Frame& frame, ZoneList& zones) override {
    const CallGuard guard(in_call_);
    if (guard.concurrent()) return Status::error(kCalledTwiceAtOnce);
    const bool fault = window_.active(seen_++);
    if (const Status shared = window_.sharedFault(fault, "the detector"); !shared.isOk()) return shared;
    const double height_m = frame.altitudeM();
    if (!frame.vehicle.valid || !std::isfinite(height_m) || height_m <= 0.0) return Status::ok();  // cannot place the zone
    const CameraModel camera(frame.intrinsics);
    LandingZone zone;
    zone.id = 1;
    zone.center_px = camera.groundToPixel(zone_m_, height_m, frame.vehicle);
    zone.radius_px = 0.5 * diameter_m_ * frame.intrinsics.fx_px / height_m;
    zone.center_ground_m = zone_m_;
    zone.diameter_m = diameter_m_;
    zone.area_m2 = kPi * 0.25 * diameter_m_ * diameter_m_;
    zone.score = zone.area_m2;
    const bool in_view = zone.center_px.x >= 0 && zone.center_px.y >= 0 && zone.center_px.x <= frame.intrinsics.width_px - 1 &&
                         zone.center_px.y <= frame.intrinsics.height_px - 1;
    if (fault && window_.fault == "nan") {
      zone.center_px = {kNaN, kNaN};
      zone.radius_px = kNaN;
      zone.center_ground_m = {kNaN, kNaN};
      zone.diameter_m = kNaN;
      zone.area_m2 = kNaN;
    } else if (fault && window_.fault == "out_of_image") {
      // Claims the ground spot below, from pixels far outside the image: a broken projection.
      zone.center_px = {-10.0 * frame.intrinsics.width_px, 12.0 * frame.intrinsics.height_px};
    } else if (!in_view) {
      return Status::ok();
    }
    zones.push_back(zone);
    return Status::ok();
  }

 private:
  Vec2 zone_m_;
  double diameter_m_ = 12.0;
  FaultWindow window_;
  std::atomic<int> in_call_{0};  ///< calls in progress (CallGuard)
  long long seen_ = 0;
};

// -------------------------------------------------------------------------------------------------
/// No moving object normally. Faults: throws, fails, stalls, a person standing on the zone centre
/// whose velocity is NaN ("nan"), or a confirmed track 30 m from the zone passing at an absurd speed
/// ("absurd_velocity").
class FaultTracker final : public TrackerStage {
  struct Config {
    double object_x_m = 8.0, object_y_m = 5.0, absurd_speed_mps = 1e6;
    FaultWindow window;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      using C = Config;
      ParamTable<C> t;
      t.add(&C::object_x_m, "object_x_m", "m", "ground x of the faulty track (nan fault: standing on the zone)");
      t.add(&C::object_y_m, "object_y_m", "m", "ground y of the faulty track");
      t.add(&C::absurd_speed_mps, "absurd_speed_mps", "m/s", "speed of the absurd_velocity track").range(0, 1e300);
      t.include(&C::window, faultWindowParams({"throw", "error", "stall", "nan", "absurd_velocity"}));
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kTracker, "safeland.testing.tracker",
                                    "TEST ONLY: no tracks; throws, fails, stalls, or gives NaN or absurdly fast tracks on chosen frames",
                                    params().specs());
  }
  Status configure(const Params& p) override {
    const Config c = params().read(p);
    object_m_ = {c.object_x_m, c.object_y_m};
    absurd_mps_ = c.absurd_speed_mps;
    window_ = c.window;
    seen_ = 0;
    return Status::ok();
  }
  void reset() override { seen_ = 0; }
  Status track(const Frame& frame, TrackList& tracks) override {
    const CallGuard guard(in_call_);
    if (guard.concurrent()) return Status::error(kCalledTwiceAtOnce);
    const bool fault = window_.active(seen_++);
    if (const Status shared = window_.sharedFault(fault, "the tracker"); !shared.isOk()) return shared;
    if (!fault || window_.fault == "stall") return Status::ok();
    Track t;
    t.id = 7;
    t.confirmed = true;
    t.age_frames = 100;
    t.radius_m = 0.4;
    t.velocity_sigma_mps = 0.1;
    t.center_px = {0.5 * frame.intrinsics.width_px, 0.5 * frame.intrinsics.height_px};
    t.box_px = {t.center_px.x - 2, t.center_px.y - 2, 4, 4};
    if (window_.fault == "nan") {
      t.center_ground_m = object_m_;
      t.velocity_mps = {kNaN, kNaN};
      t.speed_mps = kNaN;
    } else {  // absurd_velocity: 30 m east of the object spot, passing north
      t.center_ground_m = {object_m_.x + 30.0, object_m_.y};
      t.velocity_mps = {0.0, absurd_mps_};
      t.speed_mps = absurd_mps_;
    }
    tracks.push_back(t);
    return Status::ok();
  }

 private:
  Vec2 object_m_;
  double absurd_mps_ = 1e6;
  FaultWindow window_;
  std::atomic<int> in_call_{0};  ///< calls in progress (CallGuard)
  long long seen_ = 0;
};

// -------------------------------------------------------------------------------------------------
/// A 2 x 2 grid, all free, nothing below, no steering. Faults: throws, fails, stalls, NaN steering
/// and cells ("nan"), or a result whose grid size and freest cell disagree with its cells
/// ("bad_index").
class FaultOccupancy final : public OccupancyStage {
  static const ParamTable<FaultWindow>& params() {
    static const ParamTable<FaultWindow> table = faultWindowParams({"throw", "error", "stall", "nan", "bad_index"});
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kOccupancy, "safeland.testing.occupancy",
                                    "TEST ONLY: all free; throws, fails, stalls, or gives NaN or inconsistent results on chosen frames",
                                    params().specs());
  }
  Status configure(const Params& p) override {
    window_ = params().read(p);
    seen_ = 0;
    return Status::ok();
  }
  void reset() override { seen_ = 0; }
  Status evaluate(const Frame& frame, const ZoneList*, OccupancyResult& result) override {
    const CallGuard guard(in_call_);
    if (guard.concurrent()) return Status::error(kCalledTwiceAtOnce);
    const bool fault = window_.active(seen_++);
    if (const Status shared = window_.sharedFault(fault, "the occupancy stage"); !shared.isOk()) return shared;
    result.valid = true;
    result.rows = 2;
    result.cols = 2;
    const double h = frame.altitudeM();
    for (int i = 0; i < 4; ++i) {
      OccupancyCell cell;
      cell.row = i / 2;
      cell.col = i % 2;
      cell.mean_depth_m = h;
      cell.expected_depth_m = h;
      cell.valid_pixels = 100;
      cell.state = CellState::kFree;
      result.cells.push_back(cell);
    }
    result.freest_cell = 0;
    result.below = CellState::kFree;
    result.rangefinder_disagreement_m = 0.0;
    result.reason = "testing: all free";
    if (fault && window_.fault == "nan") {
      result.steer_direction_ground = {kNaN, kNaN};
      result.steer_magnitude = kNaN;
      result.rangefinder_disagreement_m = kNaN;
      for (auto& cell : result.cells) cell.obstacle_fraction = kNaN;
    } else if (fault && window_.fault == "bad_index") {
      result.rows = 3;
      result.freest_cell = 99;
    }
    return Status::ok();
  }

 private:
  FaultWindow window_;
  std::atomic<int> in_call_{0};  ///< calls in progress (CallGuard)
  long long seen_ = 0;
};

// -------------------------------------------------------------------------------------------------
/// A careless decision: straight down at `descent_mps` whatever it is given, "landed" below 0.3 m.
/// Faults: throws, fails, or stalls on chosen frames, so that a test sees what the runner and the
/// source do when the decision itself is missing or late.
class FaultDecision final : public DecisionStage {
  struct Config {
    double descent_mps = 1.0;
    FaultWindow window;
  };
  static const ParamTable<Config>& params() {
    static const ParamTable<Config> table = [] {
      ParamTable<Config> t;
      t.add(&Config::descent_mps, "descent_mps", "m/s", "vertical speed commanded").range(0.01, 20);
      t.include(&Config::window, faultWindowParams({"throw", "error", "stall"}));
      return t;
    }();
    return table;
  }

 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDecision, "safeland.testing.decision",
                                    "TEST ONLY: always descends straight down; throws, fails or stalls on chosen frames",
                                    params().specs());
  }
  Status configure(const Params& p) override {
    const Config c = params().read(p);
    descent_mps_ = c.descent_mps;
    window_ = c.window;
    seen_ = 0;
    return Status::ok();
  }
  void reset() override { seen_ = 0; }
  Status decide(const DecisionInputs& in, Decision& decision) override {
    const CallGuard guard(in_call_);
    if (guard.concurrent()) return Status::error(kCalledTwiceAtOnce);
    const bool fault = window_.active(seen_++);
    if (const Status shared = window_.sharedFault(fault, "the decision"); !shared.isOk()) return shared;
    const double height_m = in.frame ? in.frame->altitudeM() : kNaN;
    decision.setpoint.mode = SetpointMode::kVelocity;
    decision.setpoint.velocity_mps = {0.0, 0.0, -descent_mps_};
    decision.state = std::isfinite(height_m) && height_m < 0.3 ? MissionState::kLanded : MissionState::kDescend;
    decision.reason = "testing: straight down";
    return Status::ok();
  }

 private:
  double descent_mps_ = 1.0;
  FaultWindow window_;
  std::atomic<int> in_call_{0};  ///< calls in progress (CallGuard)
  long long seen_ = 0;
};

}  // namespace

SAFELAND_PLUGIN(FaultSource, FaultDetector, FaultTracker, FaultOccupancy, FaultDecision)
