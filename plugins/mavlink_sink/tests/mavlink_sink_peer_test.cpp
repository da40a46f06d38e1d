// safeland.sink.mavlink against an independent MAVLink implementation: node-mavlink
// (tests/mavlink_peer/listen.js) listens on a UDP port of 127.0.0.1 and plays a pretend autopilot
// (HEARTBEAT sysid 7, LOCAL_POSITION_NED). The sink is fed descend-with-target, hold, abort and a
// failed decision; every message node-mavlink decodes must carry the values the sink was given
// (floats equal to the float32 of the value). Skips when node or the installed package is missing.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <safeland/mavlink/node_peer.hpp>
#include <safeland/mavlink/link.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "convert.hpp"
#include "records.hpp"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using namespace safeland;
using namespace safeland::mavlink_sink;
using namespace std::chrono_literals;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using safeland::mavlink::testing::findInPath;
const fs::path kPeerDir = safeland::mavlink::testing::nodePeerDir();

double f32(double v) { return static_cast<double>(static_cast<float>(v)); }

// node listen.js as a child: its stdin is our pipe (closing it ends the peer), its stdout our lines.
class NodePeer {
 public:
  bool start(const std::string& node, const std::vector<std::string>& args) {
    int in[2], out[2];
    if (::pipe2(in, O_CLOEXEC) != 0 || ::pipe2(out, O_CLOEXEC) != 0) return false;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, in[0], 0);
    posix_spawn_file_actions_adddup2(&actions, out[1], 1);
    std::vector<std::string> argv_s{node, (kPeerDir / "listen.js").string()};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = ::posix_spawn(&pid_, node.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(in[0]);
    ::close(out[1]);
    stdin_ = in[1];
    stdout_ = out[0];
    return rc == 0;
  }
  // The next line, or empty after `timeout` / at the end.
  std::string readLine(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (const auto nl = buffer_.find('\n'); nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0 || stdout_ < 0) return {};
      pollfd p{stdout_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char chunk[4096];
      const ssize_t n = ::read(stdout_, chunk, sizeof chunk);
      if (n <= 0) {
        ::close(stdout_);
        stdout_ = -1;
        continue;
      }
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }
  // Ends the peer (closes its stdin) and returns every line it printed after those read.
  std::vector<std::string> finish() {
    std::vector<std::string> lines;
    if (stdin_ >= 0) ::close(stdin_);
    stdin_ = -1;
    for (;;) {
      std::string line = readLine(10s);
      if (line.empty() && stdout_ < 0) break;
      if (line.empty() && buffer_.empty()) break;
      lines.push_back(line);
    }
    wait();
    return lines;
  }
  ~NodePeer() {
    if (stdin_ >= 0) ::close(stdin_);
    if (stdout_ >= 0) ::close(stdout_);
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      wait();
    }
  }

 private:
  void wait() {
    if (pid_ > 0) {
      int status = 0;
      ::waitpid(pid_, &status, 0);
      pid_ = -1;
    }
  }
  pid_t pid_ = -1;
  int stdin_ = -1, stdout_ = -1;
  std::string buffer_;
};

}  // namespace

TEST(MavlinkSinkPeer, EveryMessageDecodesInNodeMavlinkWithTheSinksValues) {
  if (const std::string why = safeland::mavlink::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string node = findInPath("node");

  // The pretend autopilot: system 7, component 1, 18 m above the NED origin.
  const fs::path reply = fs::path(::testing::TempDir()) / ("mavlink_sink_peer_" + std::to_string(::getpid()) + ".json");
  std::ofstream(reply) << R"([{"name":"HEARTBEAT","sysid":7,"compid":1,"fields":{"type":2,"autopilot":12,"mavlink_version":3}},
                               {"name":"LOCAL_POSITION_NED","sysid":7,"compid":1,"fields":{"x":10,"y":5,"z":-18}}])";
  NodePeer peer;
  ASSERT_TRUE(peer.start(node, {"--reply", reply.string(), "--reply-every", "100"}));
  const std::string first = peer.readLine(20s);
  ASSERT_FALSE(first.empty()) << "listen.js printed nothing";
  const int port = json::parse(first).at("listening").get<int>();
  const std::string endpoint = "udpout:127.0.0.1:" + std::to_string(port);

  auto sink = safeland::testing::StageHarness::create<SinkStage>(
      "safeland.sink.mavlink", {{"endpoint", endpoint}, {"guided", true}, {"heartbeat_hz", 5.0},
                                {"setpoint_hz", 20.0}, {"decision_timeout_s", 0.3}});
  const fs::path dir = fs::path(::testing::TempDir()) / ("mavlink_sink_peer_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  ASSERT_TRUE(sink->open({"p.yaml", dir.string()}).isOk());
  // The sink's link is the process's link for that endpoint: the test sees what the sink heard.
  auto link = mavlink::Link::open(endpoint);
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while ((!link->autopilot() || !link->latest<mavlink::LocalPositionNed>()) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(link->autopilot()) << "no HEARTBEAT from the node peer";
  EXPECT_EQ(link->systemId(), 7);  // a companion takes its autopilot's system id
  std::this_thread::sleep_for(150ms);

  // 1. Descend with a target.
  mavlink_sink::testing::Step descend;
  descend.frame = mavlink_sink::testing::cameraFrame();
  descend.decision.state = MissionState::kDescend;
  descend.decision.reason = "zone 3 clear, descending";
  descend.decision.has_target = true;
  descend.decision.target.id = 3;
  descend.decision.target.center_px = {400.0, 300.0};
  descend.decision.target.radius_px = 40.0;
  descend.decision.target.center_ground_m = {12.5, 3.25};
  descend.decision.setpoint.mode = SetpointMode::kVelocity;
  descend.decision.setpoint.velocity_mps = {0.5, -0.25, -1.5};
  ASSERT_TRUE(sink->write(descend.build(1, 12.5)).isOk());
  std::this_thread::sleep_for(250ms);
  // 2. Hold at a point 20 m above the ground.
  mavlink_sink::testing::Step hold;
  hold.frame = mavlink_sink::testing::cameraFrame();
  hold.decision.state = MissionState::kHold;
  hold.decision.reason = "fail-safe hold: depth stale";
  hold.decision.setpoint.mode = SetpointMode::kPosition;
  hold.decision.setpoint.position_m = {10.0, 5.0, 20.0};
  ASSERT_TRUE(sink->write(hold.build(2, 12.6)).isOk());
  std::this_thread::sleep_for(250ms);
  ASSERT_TRUE(sink->write(hold.build(3, 12.7)).isOk());  // same state: no new STATUSTEXT
  std::this_thread::sleep_for(250ms);
  // 3. Abort: climb.
  mavlink_sink::testing::Step abort;
  abort.frame = mavlink_sink::testing::cameraFrame();
  abort.decision.state = MissionState::kAbort;
  abort.decision.reason = "inputs faulty for 31 frames: depth camera gone, range finder stuck";
  abort.decision.setpoint.mode = SetpointMode::kVelocity;
  abort.decision.setpoint.velocity_mps = {0.0, 0.0, 1.0};
  ASSERT_TRUE(sink->write(abort.build(4, 12.8)).isOk());
  std::this_thread::sleep_for(250ms);
  // 4. A failed decision, then nothing for longer than decision_timeout_s.
  mavlink_sink::testing::Step failed;
  failed.frame = mavlink_sink::testing::cameraFrame();
  failed.decision_valid = false;
  failed.decision_error = "mission: exception: boom";
  ASSERT_TRUE(sink->write(failed.build(5, 12.9)).isOk());
  std::this_thread::sleep_for(600ms);
  ASSERT_TRUE(sink->close({}).isOk());
  link.reset();
  std::this_thread::sleep_for(100ms);

  std::vector<json> messages;
  int crc_errors = -1;
  for (const std::string& line : peer.finish()) {
    if (line.empty()) continue;
    json j = json::parse(line);
    if (j.contains("crc_errors")) crc_errors = j["crc_errors"].get<int>();
    else messages.push_back(std::move(j));
  }
  fs::remove(reply);
  EXPECT_EQ(crc_errors, 0);
  ASSERT_FALSE(messages.empty());

  const CameraIntrinsics k = descend.frame.intrinsics;
  const double xn = (400.0 - k.cx_px) / k.fx_px, yn = (300.0 - k.cy_px) / k.fy_px;
  int heartbeats = 0, targets = 0;
  std::vector<std::pair<int, std::string>> texts;
  std::vector<std::string> phases;  // setpoint kinds in arrival order, repeats collapsed
  std::map<std::string, int> setpoint_count;
  for (const json& m : messages) {
    const json& f = m["fields"];
    SCOPED_TRACE(m.dump());
    EXPECT_EQ(m["version"], 2);
    EXPECT_EQ(m["compid"], 191);
    EXPECT_TRUE(m["sysid"] == 7 || m["sysid"] == 1);  // 1 only before the autopilot was heard
    const std::string name = m["name"].is_string() ? m["name"].get<std::string>() : "?";
    if (name == "HEARTBEAT") {
      ++heartbeats;
      EXPECT_EQ(f["type"], 18);      // MAV_TYPE_ONBOARD_CONTROLLER
      EXPECT_EQ(f["autopilot"], 8);  // MAV_AUTOPILOT_INVALID
      EXPECT_EQ(f["system_status"], 4);
      EXPECT_EQ(f["mavlink_version"], 3);
    } else if (name == "LANDING_TARGET") {
      ++targets;
      EXPECT_EQ(m["sysid"], 7);
      EXPECT_EQ(f["time_usec"], "12500000");
      EXPECT_EQ(f["target_num"], 3);
      EXPECT_EQ(f["frame"], 1);  // MAV_FRAME_LOCAL_NED
      EXPECT_EQ(f["angle_x"].get<double>(), f32(std::atan(xn)));
      EXPECT_EQ(f["angle_y"].get<double>(), f32(std::atan(yn)));
      EXPECT_EQ(f["distance"].get<double>(), f32(20.0 * std::sqrt(1.0 + xn * xn + yn * yn)));
      EXPECT_EQ(f["size_x"].get<double>(), f32(2.0 * std::atan(40.0 / k.fx_px)));
      EXPECT_EQ(f["size_y"].get<double>(), f32(2.0 * std::atan(40.0 / k.fy_px)));
      EXPECT_EQ(f["x"].get<double>(), 12.5);   // north
      EXPECT_EQ(f["y"].get<double>(), 3.25);   // east
      EXPECT_EQ(f["z"].get<double>(), 2.0);    // the ground: vehicle at down -18, 20 m above it
      EXPECT_EQ(f["q"], json::array({1.0, 0.0, 0.0, 0.0}));
      EXPECT_EQ(f["type"], 3);  // LANDING_TARGET_TYPE_VISION_OTHER
      EXPECT_EQ(f["position_valid"], 1);
    } else if (name == "STATUSTEXT") {
      texts.emplace_back(f["severity"].get<int>(), f["text"].get<std::string>());
    } else if (name == "SET_POSITION_TARGET_LOCAL_NED") {
      EXPECT_EQ(f["coordinate_frame"], 1);
      std::string kind = "?";
      const auto v = [&](const char* key) { return f[key].get<double>(); };
      const bool positions_zero = v("x") == 0 && v("y") == 0 && v("z") == 0;
      if (f["type_mask"] == 3527 && positions_zero && v("vx") == 0 && v("vy") == 0 && v("vz") == 0) kind = "zero";
      else if (f["type_mask"] == 3527 && positions_zero && v("vx") == 0.5 && v("vy") == -0.25 && v("vz") == 1.5) kind = "descend";
      else if (f["type_mask"] == 3576 && v("x") == 10 && v("y") == 5 && v("z") == -18 && v("vx") == 0 && v("vz") == 0) kind = "hold";
      else if (f["type_mask"] == 3527 && positions_zero && v("vx") == 0 && v("vy") == 0 && v("vz") == -1.0) kind = "climb";
      EXPECT_NE(kind, "?") << "a setpoint the sink was not given";
      EXPECT_EQ(f["yaw"].get<double>(), 0.0);
      EXPECT_EQ(f["afx"].get<double>(), 0.0);
      if (kind != "zero" || !phases.empty()) {  // addressed to the autopilot once it is heard
        EXPECT_EQ(f["target_system"], 7);
        EXPECT_EQ(f["target_component"], 1);
      }
      if (phases.empty() || phases.back() != kind) phases.push_back(kind);
      ++setpoint_count[kind];
    } else {
      ADD_FAILURE() << "unexpected message " << name;
    }
  }
  EXPECT_GE(heartbeats, 5);  // 5 Hz for about 2 s
  EXPECT_EQ(targets, 1);     // only the descend decision had a target
  EXPECT_EQ(phases, (std::vector<std::string>{"zero", "descend", "hold", "climb", "zero"}));
  EXPECT_GE(setpoint_count["hold"], 7);  // streamed through the hold (0.5 s at 20 Hz), never silent
  EXPECT_GE(setpoint_count["climb"], 3);
  EXPECT_GE(setpoint_count["zero"], 10);

  ASSERT_EQ(texts.size(), 7u);
  EXPECT_EQ(texts[0], std::make_pair(5, std::string("safeland guided: holding until the first decision")));
  EXPECT_EQ(texts[1], std::make_pair(6, std::string("descend: zone 3 clear, descending")));
  EXPECT_EQ(texts[2], std::make_pair(5, std::string("hold: fail-safe hold: depth stale")));
  EXPECT_EQ(texts[3], std::make_pair(4, std::string("abort: inputs faulty for 31 frames: depth camera g")));  // 50 bytes
  EXPECT_EQ(texts[4], std::make_pair(4, std::string("no decision, holding: decision mission.decision in")));
  EXPECT_EQ(texts[5].first, 4);
  EXPECT_THAT(texts[5].second, StartsWith("no decision for 0."));
  EXPECT_THAT(texts[5].second, HasSubstr("s: holding"));
  EXPECT_EQ(texts[6], std::make_pair(4, std::string("safeland stops (end): setpoints end")));

  std::ifstream in(dir / "mavlink_sink.json");
  const json stats = json::parse(in);
  EXPECT_EQ(stats["sent"]["LANDING_TARGET"], 1);
  EXPECT_EQ(stats["sent"]["STATUSTEXT"], 7);
  EXPECT_EQ(stats["autopilot"]["sysid"], 7);
  EXPECT_EQ(stats["autopilot"]["autopilot"], 12);
  EXPECT_GT(stats["link"]["parser"]["messages"].get<int>(), 10);  // the peer's replies every 100 ms
  fs::remove_all(dir);
}

// With signing_key_file the sink signs every frame (node-mavlink checks each signature with the key)
// and acts only on the autopilot's signed frames. With signing_timestamp_file it starts above the
// timestamp a previous run stored (here an hour ahead of the clock) and stores its last one. The
// node peer, as an autopilot on the MAVLink C library does, signs above the newest of our
// timestamps it accepted; a reply it sent before hearing us (an hour below the stored timestamp)
// would be refused, since streams not yet seen must start above the stored timestamp.
TEST(MavlinkSinkPeer, SignedSinkSignsEveryFrameAndHearsTheSignedAutopilot) {
  if (const std::string why = safeland::mavlink::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string node = findInPath("node");
  const fs::path dir = fs::path(::testing::TempDir()) / ("mavlink_sink_signed_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string key_hex = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";  // sha256("abc")
  const fs::path key_file = dir / "key.hex";
  std::ofstream(key_file) << key_hex << "\n";
  fs::permissions(key_file, fs::perms::owner_read | fs::perms::owner_write);
  const fs::path reply = dir / "reply.json";
  std::ofstream(reply) << R"([{"name":"HEARTBEAT","sysid":7,"compid":1,"fields":{"type":2,"autopilot":12,"mavlink_version":3}}])";

  NodePeer peer;
  ASSERT_TRUE(peer.start(node, {"--reply", reply.string(), "--reply-every", "100", "--key", key_hex}));
  const std::string first = peer.readLine(20s);
  ASSERT_FALSE(first.empty()) << "listen.js printed nothing";
  const std::string endpoint = "udpout:127.0.0.1:" + std::to_string(json::parse(first).at("listening").get<int>());

  const fs::path timestamp_file = dir / "signing_timestamp";
  const std::uint64_t stored = mavlink::signingTimestamp(std::chrono::system_clock::now()) + 3600ull * 100000ull;
  mavlink::writeSigningTimestampFile(timestamp_file.string(), stored);
  auto sink = safeland::testing::StageHarness::create<SinkStage>(
      "safeland.sink.mavlink", {{"endpoint", endpoint}, {"guided", true}, {"heartbeat_hz", 5.0},
                                {"signing_key_file", key_file.string()}, {"signing_link_id", 4},
                                {"signing_timestamp_file", timestamp_file.string()}, {"send_setup_signing", true}});
  ASSERT_TRUE(sink->open({"p.yaml", dir.string()}).isOk());
  mavlink::LinkOptions same;  // the sink's options: a shared link must be opened with them
  same.signing = mavlink::SigningOptions{mavlink::signingKeyFromPassphrase("abc"), 4, false};
  auto link = mavlink::Link::open(endpoint, same);
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (!link->autopilot() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(5ms);
  ASSERT_TRUE(link->autopilot()) << "the signed HEARTBEAT of the node peer was not accepted";
  std::this_thread::sleep_for(400ms);
  ASSERT_TRUE(sink->close({}).isOk());
  const mavlink::ParserStats heard = link->stats().parser;
  link.reset();

  int signed_ok = 0, other = 0, below_stored = 0, setup_signing = 0;
  std::uint64_t newest_seen = 0;
  json expected_key = json::array();
  for (std::size_t i = 0; i < 32; ++i) expected_key.push_back(std::stoi(key_hex.substr(2 * i, 2), nullptr, 16));
  for (const std::string& line : peer.finish()) {
    if (line.empty()) continue;
    const json j = json::parse(line);
    if (j.contains("crc_errors")) continue;
    if (j.value("name", "") == "SETUP_SIGNING") {  // addressed to the autopilot heard, with our key
      ++setup_signing;
      const json& f = j["fields"];
      EXPECT_EQ(f["target_system"], 7);
      EXPECT_EQ(f["target_component"], 1);
      EXPECT_EQ(f["secret_key"], expected_key);
      EXPECT_GT(std::stoull(f["initial_timestamp"].get<std::string>()), stored) << "above what the previous run signed";
    }
    if (j.contains("signature") && j["signature"]["matches"] == true && j["signature"]["link_id"] == 4) {
      ++signed_ok;
      const auto timestamp = j["signature"]["timestamp"].get<std::uint64_t>();
      below_stored += timestamp <= stored;
      newest_seen = std::max(newest_seen, timestamp);
    } else {
      ++other;
    }
  }
  EXPECT_EQ(below_stored, 0) << "frames signed at or below the timestamp the previous run stored";
  EXPECT_GE(setup_signing, 1) << "send_setup_signing: no SETUP_SIGNING decoded by node-mavlink";
  EXPECT_LE(setup_signing, 3);
  EXPECT_GE(mavlink::readSigningTimestampFile(timestamp_file.string()).value(), newest_seen);
  EXPECT_GE(signed_ok, 3);  // heartbeats at 5 Hz and the setpoint stream for about half a second
  EXPECT_EQ(other, 0) << "frames the sink sent unsigned or with a signature node-mavlink rejects";
  EXPECT_GE(heard.signed_verified, 3u);
  EXPECT_EQ(heard.bad_signature, 0u);

  std::ifstream in(dir / "mavlink_sink.json");
  const json stats = json::parse(in);
  EXPECT_EQ(stats["link"]["signing"]["on"], true);
  EXPECT_GE(stats["link"]["signing"]["verified"].get<int>(), 3);
  fs::remove_all(dir);
}
