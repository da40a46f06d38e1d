// safeland.sink.mavlink: the decision to an autopilot over MAVLink (plugins/mavlink_sink/README.md).
//   HEARTBEAT (onboard controller) at heartbeat_hz, from the sink's own thread;
//   LANDING_TARGET for each decision with a target (at most landing_target_hz);
//   STATUSTEXT on every state change, with the reason;
//   guided: SET_POSITION_TARGET_LOCAL_NED streamed at setpoint_hz from the sink's own thread, so
//   the stream never stops while the sink is open: a missing or invalid decision, or none for
//   decision_timeout_s, turns it into a zero-velocity hold, announced in a STATUSTEXT.
// At close, DIR/mavlink_sink.json: what was sent, the link's counters, the autopilot heard.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <safeland/json.hpp>
#include <safeland/mavlink/link.hpp>
#include <safeland/mavlink/stage_signing.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/plugin.hpp>

#include "convert.hpp"

namespace {

using namespace safeland;
using namespace safeland::mavlink_sink;
using Clock = std::chrono::steady_clock;

/// The parameters, one line each (defaults: the members' initial values).
struct MavlinkSinkConfig {
  std::string endpoint = "udpout:127.0.0.1:14550";
  bool guided = false;
  double heartbeat_hz = 1.0, setpoint_hz = 10.0, landing_target_hz = 30.0;
  std::string landing_target = "both";
  double camera_yaw_deg = 90.0;
  std::optional<int> target_system, target_component;  // unset: the autopilot heard on the link
  int source_system = 0, source_component = 191;
  mavlink::SigningParams signing;
  bool send_setup_signing = false;
  double decision_timeout_s = 0.5, telemetry_max_age_s = 1.0;
  std::string decision_stream, frame_stream, stats_file = "mavlink_sink.json";
};

const ParamTable<MavlinkSinkConfig>& mavlinkSinkParams() {
  using C = MavlinkSinkConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::endpoint, "endpoint", "", "MAVLink link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or serial:DEVICE:BAUD, HOST IPv4 or [IPV6] (udpout:[::1]:14550) (shared with any other stage on the same endpoint)");
    t.add(&C::guided, "guided", "", "stream the decision's setpoints (PX4 offboard / ArduPilot guided); never silent while open");
    t.add(&C::heartbeat_hz, "heartbeat_hz", "Hz", "HEARTBEAT rate").range(0.2, 50.0);
    t.add(&C::setpoint_hz, "setpoint_hz", "Hz", "SET_POSITION_TARGET_LOCAL_NED rate when guided (PX4 needs more than 2 Hz)").range(2.5, 100.0);
    t.add(&C::landing_target_hz, "landing_target_hz", "Hz", "at most this many LANDING_TARGET per second, one per decision with a target; 0 = none").range(0.0, 100.0);
    t.add(&C::landing_target, "landing_target", "", "LANDING_TARGET form: both (angles + local position, position_valid=1: PX4), angles (position_valid=0: current ArduPilot), position").oneOf({"both", "angles", "position"});
    t.add(&C::camera_yaw_deg, "camera_yaw_deg", "deg", "heading of the image's u axis (right) relative to the vehicle's nose, clockwise; 90 = image top at the nose").range(-180.0, 180.0);
    t.optional(&C::target_system, "target_system", -1, "", "system id of the autopilot addressed by setpoints; unset = the one heard on the link (1 until heard)").range(0, 255);
    t.optional(&C::target_component, "target_component", -1, "", "component id addressed; unset = the autopilot's (1 until heard)").range(0, 255);
    t.add(&C::source_system, "source_system", "", "our system id; 0 = the autopilot's (MAVLink convention for a companion computer), 1 until heard").range(0, 255);
    t.add(&C::source_component, "source_component", "", "our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER)").range(1, 255);
    t.include(&C::signing, mavlink::signingParamTable());
    t.add(&C::send_setup_signing, "send_setup_signing", "",
          "with signing: give the autopilot the key, SETUP_SIGNING sent 3 times with the heartbeats once it is heard. The key travels in clear: only over a wired link nobody else can reach (USB, a UART), never a radio or a network");
    t.add(&C::decision_timeout_s, "decision_timeout_s", "s", "guided: no decision for this long turns the stream into a zero-velocity hold").range(0.05, 10.0);
    t.add(&C::telemetry_max_age_s, "telemetry_max_age_s", "s", "LOCAL_POSITION_NED older than this is not used to place the ground in NED").range(0.01, 60.0);
    t.add(&C::decision_stream, "decision_stream", "", "decision stream to send (empty = the first one in the record)");
    t.add(&C::frame_stream, "frame_stream", "", "frame stream whose intrinsics and height place the target (empty = the first one)");
    t.add(&C::stats_file, "stats_file", kOutputFileUnit, "written at close: messages sent, link counters, autopilot heard; relative to the output directory");
    return t;
  }();
  return table;
}

class MavlinkSink final : public SinkStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSink, "safeland.sink.mavlink",
        "sends the decision to an autopilot: HEARTBEAT, LANDING_TARGET, STATUSTEXT and, when guided, SET_POSITION_TARGET_LOCAL_NED",
        mavlinkSinkParams().specs());
  }

  ~MavlinkSink() override { stopThread(); }

  Status configure(const Params& p) override {
    const MavlinkSinkConfig c = mavlinkSinkParams().read(p);
    endpoint_ = c.endpoint;
    try {
      mavlink::parseEndpoint(endpoint_);
    } catch (const mavlink::LinkError& e) {
      return Status::error(std::string("parameter 'endpoint': ") + e.what());
    }
    guided_ = c.guided;
    heartbeat_period_ = period(c.heartbeat_hz);
    setpoint_period_ = period(c.setpoint_hz);
    landing_target_period_ = c.landing_target_hz > 0 ? period(c.landing_target_hz) : Clock::duration::zero();
    send_landing_target_ = c.landing_target_hz > 0;
    form_ = c.landing_target;
    camera_yaw_rad_ = c.camera_yaw_deg * 3.14159265358979323846 / 180.0;
    target_system_ = c.target_system;
    target_component_ = c.target_component;
    options_.system_id = static_cast<std::uint8_t>(c.source_system);
    options_.component_id = static_cast<std::uint8_t>(c.source_component);
    if (std::string error; !mavlink::signingFromParams(c.signing, options_.signing, error)) return Status::error(error);
    signing_timestamp_file_ = c.signing.timestamp_file;
    send_setup_signing_ = c.send_setup_signing;
    if (send_setup_signing_ && !options_.signing)
      return Status::error("parameter 'send_setup_signing': needs 'signing_key_file' (the key to send)");
    decision_timeout_ = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(c.decision_timeout_s));
    telemetry_max_age_ = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(c.telemetry_max_age_s));
    decision_stream_ = c.decision_stream;
    frame_stream_ = c.frame_stream;
    stats_file_ = c.stats_file;
    if (const std::string problem = outputNameProblem("stats_file", stats_file_); !problem.empty()) return Status::error(problem);
    return Status::ok();
  }

  Status open(const RunInfo& info) override {
    try {
      link_ = mavlink::Link::open(endpoint_, options_);
    } catch (const mavlink::LinkError& e) {
      return Status::error(e.what());
    }
    if (std::string error; options_.signing && !signing_clock_.start(signing_timestamp_file_, *link_, error)) {
      link_.reset();
      return Status::error(error);
    }
    start_ = Clock::now();
    output_dir_ = info.output_dir;
    for (auto& c : sent_) c = 0;
    setup_signing_sent_ = 0;  // each open gives the key again (the thread starts below)
    not_sent_ = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      setpoint_ = holdSetpoint();
      last_decision_ = Clock::now();
      stale_ = false;
      stop_ = false;
      send_now_ = false;
    }
    last_key_.clear();
    last_landing_target_ = Clock::time_point{};
    landing_target_problem_.clear();
    setpoint_problem_.clear();
    if (guided_) status(kSeverityNotice, "safeland guided: holding until the first decision");
    thread_ = std::thread([this] { run(); });
    return Status::ok();
  }

  Status write(const FrameRecord& record) override {
    if (!link_) return Status::error("mavlink sink: write before open");
    const StreamView* decision_view = find(record, StreamType::kDecision, decision_stream_);
    const StreamView* frame_view = find(record, StreamType::kFrame, frame_stream_);
    const Frame* frame = frame_view && frame_view->valid ? &frame_view->as<Frame>() : nullptr;

    if (!decision_view || !decision_view->valid) {
      const std::string why = !decision_view ? (decision_stream_.empty() ? std::string("no decision stream in the record")
                                                                         : "no decision stream '" + decision_stream_ + "'")
                                             : "decision " + decision_view->name + " invalid: " + decision_view->error;
      announce("no-decision:" + why, kSeverityWarning, "no decision, holding: " + why);
      updateSetpoint(holdSetpoint());
      return Status::ok();
    }
    const Decision& d = decision_view->as<Decision>();
    announce(std::string("state:") + toString(d.state), severityFor(d.state), std::string(toString(d.state)) + ": " + d.reason);

    const std::optional<mavlink::GroundFrame> ground = groundFrame(frame);
    if (d.has_target && send_landing_target_) sendLandingTarget(d.target, frame, ground, record.time_s);

    if (guided_) {
      std::string why;
      const mavlink::SetPositionTargetLocalNed sp = setpointMessage(d.setpoint, ground, &why);
      if (why != setpoint_problem_) {
        setpoint_problem_ = why;
        if (!why.empty()) status(kSeverityNotice, why);
      }
      updateSetpoint(sp);
    }
    return Status::ok();
  }

  Status close(const RunSummary& summary) override {
    if (!link_) return Status::ok();
    if (guided_)
      status(kSeverityWarning, "safeland stops (" + (summary.stop_reason.empty() ? std::string("end") : summary.stop_reason) +
                                   "): setpoints end");
    stopThread();
    if (options_.signing) signing_clock_.store(*link_);
    const mavlink::LinkStats s = link_->stats();
    const Status written = writeStats(s);
    link_.reset();
    if (s.send_errors > 0) return Status::error("mavlink sink: " + std::to_string(s.send_errors) + " frame(s) not sent: " + s.last_error);
    return written;
  }

 private:
  static Clock::duration period(double hz) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / hz));
  }

  static const StreamView* find(const FrameRecord& record, StreamType type, const std::string& name) {
    for (const StreamView& s : record.streams)
      if (s.type == type && (name.empty() || s.name == name)) return &s;
    return nullptr;
  }

  // Every message goes through here: counted by type (the sender thread sends too).
  void send(const mavlink::Message& m) {
    if (link_->send(m)) ++sent_[m.index()];
    else ++not_sent_;
  }

  void status(std::uint8_t severity, const std::string& text) { send(statusText(severity, text)); }

  Status writeStats(const mavlink::LinkStats& s) const {
    nlohmann::json j;
    j["endpoint"] = endpoint_;
    j["guided"] = guided_;
    nlohmann::json sent = nlohmann::json::object();
    for (std::size_t i = 0; i < sent_.size(); ++i) {
      if (sent_[i] == 0) continue;
      sent[mavlink::knownMessages()[i].name] = sent_[i].load();  // knownMessages() is in Message's order
    }
    j["sent"] = sent;
    j["not_sent"] = not_sent_.load();
    j["link"] = {{"frames_sent", s.frames_sent}, {"bytes_sent", s.bytes_sent}, {"send_errors", s.send_errors},
                 {"send_no_peer", s.send_no_peer}, {"receive_errors", s.receive_errors}, {"reads", s.reads},
                 {"reopens", s.reopens}, {"last_error", s.last_error},
                 {"parser", {{"bytes_received", s.parser.bytes_received}, {"bytes_discarded", s.parser.bytes_discarded},
                             {"messages", s.parser.messages}, {"bad_crc", s.parser.bad_crc},
                             {"unknown_msgid", s.parser.unknown_msgid}, {"sequence_lost", s.parser.sequence_lost}}},
                 {"signing", mavlink::signingStatsJson(options_.signing.has_value(), s.parser)}};
    if (options_.signing) j["link"]["signing"]["timestamp"] = signing_clock_.statsJson();
    const auto ap = link_->autopilot();
    j["autopilot"] = ap ? nlohmann::json{{"sysid", ap->sysid}, {"compid", ap->compid}, {"type", ap->heartbeat.type},
                                         {"autopilot", ap->heartbeat.autopilot}}
                        : nlohmann::json(nullptr);
    const std::filesystem::path path = std::filesystem::path(output_dir_) / stats_file_;
    std::error_code ec;
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
    const std::string problem = writeFileWhole(path, j.dump(2) + "\n");
    return problem.empty() ? Status::ok() : Status::error(problem);
  }

  // A STATUSTEXT when `key` (the state, or the kind of trouble) changes.
  void announce(const std::string& key, std::uint8_t severity, const std::string& text) {
    bool was_stale;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      was_stale = stale_;
    }
    if (key == last_key_ && !was_stale) return;
    last_key_ = key;
    status(severity, text);
  }

  // The ground plane in NED: the vehicle's latest NED down plus the frame's height above ground.
  std::optional<mavlink::GroundFrame> groundFrame(const Frame* frame) const {
    if (!frame) return std::nullopt;
    const double height_m = frame->altitudeM();
    const auto pos = link_->latest<mavlink::LocalPositionNed>();
    if (!pos || !std::isfinite(height_m) || Clock::now() - pos->time.steady > telemetry_max_age_ || !std::isfinite(pos->message.z))
      return std::nullopt;
    mavlink::GroundFrame g;
    g.ground_down_m = static_cast<double>(pos->message.z) + height_m;
    g.camera_yaw_rad = camera_yaw_rad_;
    return g;
  }

  void sendLandingTarget(const LandingZone& zone, const Frame* frame, const std::optional<mavlink::GroundFrame>& ground,
                         double time_s) {
    const Clock::time_point now = Clock::now();
    if (last_landing_target_ != Clock::time_point{} && now - last_landing_target_ < landing_target_period_) return;
    mavlink::LandingTarget m;
    m.time_usec = std::isfinite(time_s) && time_s > 0 ? static_cast<std::uint64_t>(std::llround(time_s * 1e6)) : 0;
    m.target_num = static_cast<std::uint8_t>(std::clamp(zone.id, 0, 255));
    // ArduPilot (AC_PrecLand_MAVLink) drops every LANDING_TARGET whose frame is not BODY_FRD or
    // LOCAL_FRD, the angle form included; PX4 reads the position form in LOCAL_NED.
    m.frame = form_ == "angles" ? kMavFrameBodyFrd : kMavFrameLocalNed;
    std::string problem;
    const std::optional<ImageAngles> angles = frame ? imageAngles(zone, *frame, camera_yaw_rad_) : std::nullopt;
    const bool want_angles = form_ != "position", want_position = form_ != "angles";
    if (want_angles) {
      if (angles) {
        m.angle_x = static_cast<float>(angles->angle_x_rad);
        m.angle_y = static_cast<float>(angles->angle_y_rad);
        m.distance = static_cast<float>(angles->distance_m);
        m.size_x = static_cast<float>(angles->size_x_rad);
        m.size_y = static_cast<float>(angles->size_y_rad);
      } else {
        problem = frame ? "no LANDING_TARGET: camera intrinsics unusable" : "no LANDING_TARGET: no frame in the record";
      }
    }
    const bool position_ok = ground && std::isfinite(zone.center_ground_m.x) && std::isfinite(zone.center_ground_m.y);
    if (want_position && position_ok) {
      const mavlink::NedVector p = ground->positionToNed({zone.center_ground_m.x, zone.center_ground_m.y, 0.0});
      m.x = static_cast<float>(p.north);
      m.y = static_cast<float>(p.east);
      m.z = static_cast<float>(p.down);
      m.q = {1.0f, 0.0f, 0.0f, 0.0f};
      m.type = kLandingTargetVisionOther;
      m.position_valid = 1;
    } else if (want_position && form_ == "position") {
      problem = "no LANDING_TARGET: no LOCAL_POSITION_NED and height to place it";
    }
    if (problem != landing_target_problem_) {
      landing_target_problem_ = problem;
      if (!problem.empty()) status(kSeverityNotice, problem);
    }
    if (!problem.empty()) return;
    send(m);
    last_landing_target_ = now;
  }

  void updateSetpoint(const mavlink::SetPositionTargetLocalNed& sp) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      setpoint_ = sp;
      last_decision_ = Clock::now();
      stale_ = false;
      send_now_ = guided_;
    }
    wake_.notify_one();
  }

  void sendSetpoint(mavlink::SetPositionTargetLocalNed sp) {
    const auto ap = link_->autopilot();
    sp.target_system = static_cast<std::uint8_t>(target_system_ ? *target_system_ : ap ? ap->sysid : 1);
    sp.target_component = static_cast<std::uint8_t>(target_component_ ? *target_component_ : ap ? ap->compid : 1);
    sp.time_boot_ms = static_cast<std::uint32_t>(
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start_).count());
    send(sp);
  }

  // SETUP_SIGNING carries no answer (common.xml), so it goes a few times in case one is lost; only
  // once an autopilot is heard (or target_system is given), so that it is addressed to it.
  static constexpr int kSetupSigningSends = 3;
  void sendSetupSigning() {
    const auto ap = link_->autopilot();
    if (!ap && !target_system_) return;
    mavlink::SetupSigning m;
    m.target_system = static_cast<std::uint8_t>(target_system_ ? *target_system_ : ap->sysid);
    m.target_component = static_cast<std::uint8_t>(target_component_ ? *target_component_ : ap ? ap->compid : 1);
    m.secret_key = options_.signing->key;
    // The autopilot's timestamp starts here: at least the clock and what this link has signed.
    m.initial_timestamp = std::max(mavlink::signingTimestamp(std::chrono::system_clock::now()), link_->signingTimestamp() + 1);
    send(m);
    ++setup_signing_sent_;
  }

  void run() {
    Clock::time_point next_heartbeat = Clock::now();
    Clock::time_point next_setpoint = Clock::now() + setpoint_period_;
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      const Clock::time_point now = Clock::now();
      if (now >= next_heartbeat) {
        lock.unlock();
        mavlink::Heartbeat hb;
        hb.type = kMavTypeOnboardController;
        hb.autopilot = kMavAutopilotInvalid;
        hb.system_status = kMavStateActive;
        send(hb);
        if (send_setup_signing_ && setup_signing_sent_ < kSetupSigningSends) sendSetupSigning();
        if (options_.signing) signing_clock_.tick(*link_);
        lock.lock();
        next_heartbeat = std::max(next_heartbeat + heartbeat_period_, now);
        continue;
      }
      if (guided_ && (send_now_ || now >= next_setpoint)) {
        bool went_stale = false;
        if (!stale_ && now - last_decision_ > decision_timeout_) {
          stale_ = true;
          went_stale = true;
          setpoint_ = holdSetpoint();
        }
        send_now_ = false;
        const mavlink::SetPositionTargetLocalNed sp = setpoint_;
        const double since_s = std::chrono::duration<double>(now - last_decision_).count();
        lock.unlock();
        if (went_stale) {
          char text[64];
          std::snprintf(text, sizeof text, "no decision for %.1f s: holding", since_s);
          status(kSeverityWarning, text);
        }
        sendSetpoint(sp);
        lock.lock();
        next_setpoint = now + setpoint_period_;
        continue;
      }
      wake_.wait_until(lock, guided_ ? std::min(next_heartbeat, next_setpoint) : next_heartbeat,
                       [this] { return stop_ || send_now_; });
    }
  }

  void stopThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    if (thread_.joinable()) thread_.join();
  }

  // Parameters.
  std::string endpoint_;
  mavlink::LinkOptions options_;
  bool guided_ = false;
  Clock::duration heartbeat_period_{}, setpoint_period_{}, landing_target_period_{}, decision_timeout_{}, telemetry_max_age_{};
  bool send_landing_target_ = true;
  std::string form_;
  double camera_yaw_rad_ = 0.0;
  std::optional<int> target_system_, target_component_;
  std::string decision_stream_, frame_stream_, stats_file_;

  // Runner thread.
  std::shared_ptr<mavlink::Link> link_;
  std::string signing_timestamp_file_;
  bool send_setup_signing_ = false;
  int setup_signing_sent_ = 0;  // sender thread
  mavlink::SigningTimestampKeeper signing_clock_;
  Clock::time_point start_{};
  std::string output_dir_;
  std::array<std::atomic<std::uint64_t>, std::variant_size_v<mavlink::Message>> sent_{};
  std::atomic<std::uint64_t> not_sent_{0};
  std::string last_key_;
  Clock::time_point last_landing_target_{};
  std::string landing_target_problem_, setpoint_problem_;

  // Shared with the sender thread.
  std::mutex mutex_;
  std::condition_variable wake_;
  mavlink::SetPositionTargetLocalNed setpoint_;
  Clock::time_point last_decision_{};
  bool stale_ = false, stop_ = false, send_now_ = false;
  std::thread thread_;
};

}  // namespace

SAFELAND_PLUGIN(MavlinkSink)
