// safeland.source.live: telemetry at a frame's time (no sockets), telemetry over UDP loopback from a
// second Link and from node-mavlink (tests/mavlink_peer/send.js), a GStreamer videotestsrc camera
// that ends and is reopened, and one end-to-end run (live source + detector + decision + MAVLink
// sink) whose vehicle state arrives only over MAVLink, with the sink's output read back.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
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
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/mavlink/node_peer.hpp>
#include <safeland/framework/pipeline.hpp>
#include <safeland/mavlink/link.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/telemetry/at_time.hpp>

namespace {

namespace fs = std::filesystem;
namespace ml = safeland::mavlink;
using namespace safeland;
using namespace safeland::telemetry;
using namespace std::chrono_literals;
using nlohmann::json;
using ::testing::HasSubstr;

using safeland::mavlink::testing::findInPath;
const fs::path kPeerDir = safeland::mavlink::testing::nodePeerDir();
constexpr double kPi = 3.14159265358979323846;


/// Why node-mavlink cannot be used here (empty when it can).

/// Why a GStreamer videotestsrc camera cannot be used here (empty when it can).
std::string gstreamerMissing() {
  const std::string info = cv::getBuildInformation();
  const auto at = info.find("GStreamer:");
  if (at == std::string::npos || info.substr(at, 40).find("YES") == std::string::npos)
    return "this OpenCV was built without GStreamer";
  cv::VideoCapture probe("videotestsrc num-buffers=1 ! video/x-raw,width=32,height=24 ! videoconvert ! appsink",
                         cv::CAP_GSTREAMER);
  cv::Mat m;
  if (!probe.isOpened() || !probe.read(m))
    return "GStreamer's videotestsrc/appsink are not available (Debian: gstreamer1.0-plugins-base, installed by scripts/setup.sh)";
  return {};
}

std::string tempDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("live_source_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

/// A textured MJPEG video (OpenCV's own encoder: no external codec needed).
std::string writeVideo(const std::string& dir, int frames, double fps) {
  const std::string path = dir + "/camera.avi";
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(160, 120));
  EXPECT_TRUE(writer.isOpened());
  cv::RNG rng(7);
  for (int i = 0; i < frames; ++i) {
    cv::Mat image(120, 160, CV_8UC3);
    rng.fill(image, cv::RNG::UNIFORM, 40, 200);
    cv::rectangle(image, cv::Rect(60, 30, 60, 60), cv::Scalar(80, 150, 80), cv::FILLED);
    writer.write(image);
  }
  return path;
}

double nowS() { return seconds(Clock::now()); }

// ---- telemetry at a time, no sockets --------------------------------------------------------------

template <class M>
Timed<M> at(double t_s, const M& m) {
  return {t_s, m};
}

ml::LocalPositionNed position(float x, float y, float z, float vx, float vy, float vz) {
  ml::LocalPositionNed p;
  p.x = x, p.y = y, p.z = z, p.vx = vx, p.vy = vy, p.vz = vz;
  return p;
}
ml::Attitude attitude(float roll, float pitch, float yaw) {
  ml::Attitude a;
  a.roll = roll, a.pitch = pitch, a.yaw = yaw;
  return a;
}
ml::DistanceSensor range(std::uint16_t cm, std::uint16_t min_cm = 20, std::uint16_t max_cm = 4000, std::uint8_t orientation = 25) {
  ml::DistanceSensor d;
  d.current_distance = cm, d.min_distance = min_cm, d.max_distance = max_cm, d.orientation = orientation;
  return d;
}

TEST(LiveTelemetry, InterpolatedToTheFrameTimeAndTransformedToGround) {
  TelemetryInput in;
  in.position = {at(100.0, position(10, 5, -20, 1, 2, 0.5f)), at(100.1, position(10.2f, 5.4f, -19.9f, 1, 2, 0.5f))};
  in.attitude = {at(100.0, attitude(0, 0, 3.1f)), at(100.1, attitude(0, 0, -3.1f))};  // across +-pi
  in.distance = {at(100.0, range(2000)), at(100.1, range(1990))};
  TelemetryOptions o;
  const TelemetryResult r = telemetryAt(in, 100.05, o);
  ASSERT_TRUE(r.vehicle.valid) << r.missing;
  ASSERT_TRUE(r.height_m);
  EXPECT_NEAR(*r.height_m, 19.95, 1e-6);
  EXPECT_NEAR(r.vehicle.position_m.x, 10.1, 1e-5);   // north
  EXPECT_NEAR(r.vehicle.position_m.y, 5.2, 1e-5);    // east
  EXPECT_NEAR(r.vehicle.position_m.z, 19.95, 1e-6);  // up = the measured height, not -NED z
  EXPECT_NEAR(r.vehicle.velocity_mps.x, 1.0, 1e-6);
  EXPECT_NEAR(r.vehicle.velocity_mps.y, 2.0, 1e-6);
  EXPECT_NEAR(r.vehicle.velocity_mps.z, -0.5, 1e-6);  // NED down 0.5 m/s = sinking
  // yaw half way between 3.1 and -3.1 the short way is pi; ground yaw = pi + pi/2 -> -pi/2.
  EXPECT_NEAR(r.vehicle.yaw_rad, ml::wrapAngle(kPi + kPi / 2), 1e-5);
}

TEST(LiveTelemetry, HeightNeverFromNedZAndStaleSamplesAreNotUsed) {
  TelemetryInput in;
  in.position = {at(10.0, position(0, 0, -30, 0, 0, 0))};
  in.attitude = {at(10.0, attitude(0, 0, 0))};
  TelemetryOptions o;
  TelemetryResult r = telemetryAt(in, 10.1, o);
  EXPECT_FALSE(r.vehicle.valid);
  EXPECT_FALSE(r.height_m);
  EXPECT_THAT(r.missing, HasSubstr("no height above ground"));

  in.distance = {at(10.0, range(3000))};
  r = telemetryAt(in, 10.1, o);
  ASSERT_TRUE(r.vehicle.valid) << r.missing;
  EXPECT_NEAR(r.vehicle.position_m.z, 30.0, 1e-9);
  // Older than telemetry_max_age_s (0.5 s): nothing.
  r = telemetryAt(in, 10.6, o);
  EXPECT_FALSE(r.vehicle.valid);
  EXPECT_FALSE(r.height_m);
  EXPECT_THAT(r.missing, HasSubstr("no fresh LOCAL_POSITION_NED"));
  // Samples on both sides but a gap: the nearer one, when it is fresh enough.
  in.position.push_back(at(12.0, position(0, 0, -10, 0, 0, 0)));
  EXPECT_FALSE(telemetryAt(in, 11.0, o).vehicle.valid);
}

TEST(LiveTelemetry, RangeFinderLimitsOrientationTiltAndAltitudeFallback) {
  EXPECT_FALSE(rangeM(range(10, 20, 4000), 25));          // below min_distance
  EXPECT_FALSE(rangeM(range(4100, 20, 4000), 25));        // beyond max_distance
  EXPECT_FALSE(rangeM(range(0, 0, 4000), 25));            // no reading
  EXPECT_FALSE(rangeM(range(500, 20, 4000, 0), 25));      // forward-looking sensor
  EXPECT_NEAR(*rangeM(range(500, 20, 4000, 0), -1), 5.0, 1e-12);
  EXPECT_NEAR(*rangeM(range(1234), 25), 12.34, 1e-12);

  TelemetryInput in;
  in.position = {at(1.0, position(0, 0, -5, 0, 0, 0))};
  in.attitude = {at(1.0, attitude(0.2f, -0.1f, 0))};
  in.distance = {at(1.0, range(1000))};
  TelemetryOptions o;
  EXPECT_NEAR(*telemetryAt(in, 1.0, o).height_m, 10.0 * std::cos(0.2f) * std::cos(-0.1f), 1e-6);
  o.tilt_compensation = false;
  EXPECT_NEAR(*telemetryAt(in, 1.0, o).height_m, 10.0, 1e-9);

  ml::Altitude alt;
  alt.bottom_clearance = -1.0f;
  alt.altitude_terrain = 7.5f;
  in.altitude = {at(1.0, alt)};
  in.distance = {at(1.0, range(5000))};  // out of range: the ALTITUDE message is used (auto)
  EXPECT_NEAR(*telemetryAt(in, 1.0, o).height_m, 7.5, 1e-6);
  alt.bottom_clearance = 6.0f;
  in.altitude = {at(1.0, alt)};
  EXPECT_NEAR(*telemetryAt(in, 1.0, o).height_m, 6.0, 1e-6);
  o.height_source = "distance_sensor";
  EXPECT_FALSE(telemetryAt(in, 1.0, o).height_m);
  alt.bottom_clearance = -1.0f;
  alt.altitude_terrain = -1001.0f;  // unknown
  in.altitude = {at(1.0, alt)};
  o.height_source = "altitude";
  EXPECT_FALSE(telemetryAt(in, 1.0, o).height_m);
}

// ---- the stage ----------------------------------------------------------------------------------------

TEST(LiveSource, ParametersAreChecked) {
  EXPECT_THROW(safeland::testing::StageHarness::create<SourceStage>("safeland.source.live", {}), std::runtime_error);
  try {
    safeland::testing::StageHarness::create<SourceStage>("safeland.source.live", {{"camera", std::string("0")}});
    ADD_FAILURE() << "no fx_px accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'fx_px'"));
  }
  try {
    safeland::testing::StageHarness::create<SourceStage>("safeland.source.live",
                                               {{"camera", std::string("0")}, {"fx_px", 100.0}, {"endpoint", std::string("udpin:nohost")}});
    ADD_FAILURE() << "bad endpoint accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'endpoint'"));
  }
}

/// Reads until a frame comes (or `timeout`), counting "no frame yet" answers.
Status readFrame(SourceStage& source, Frame& frame, std::chrono::milliseconds timeout, int* not_ready = nullptr) {
  GroundTruth truth;
  const auto end = Clock::now() + timeout;
  for (;;) {
    const Status s = source.read(frame, truth);
    if (!s.isNotReady() || Clock::now() > end) return s;
    if (not_ready) ++*not_ready;
  }
}

// The telemetry of a hovering, descending vehicle sent by a second Link over UDP loopback: frames
// get its state; once it stops, frames get none (stale) and the run goes on.
TEST(LiveSource, TelemetryFromASecondLinkAndStaleTelemetryLeavesNoVehicleState) {
  const std::string dir = tempDir("link");
  const std::string video = writeVideo(dir, 60, 30.0);
  auto listen = ml::Link::open("udpin:127.0.0.1:0");
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live", {{"video_file", video}, {"fx_px", 200.0}, {"endpoint", std::string("udpin:127.0.0.1:0")},
                               {"stats_file", dir + "/live.json"}});
  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(listen->localPort()));
  std::atomic<bool> stop{false};
  std::thread sender([&] {
    for (int i = 0; i < 40 && !stop; ++i) {  // 0.8 s at 50 Hz
      ml::Heartbeat hb;
      hb.type = 2, hb.autopilot = 12;
      if (i % 10 == 0) autopilot->send(hb);
      autopilot->send(position(3.0f, -4.0f, -20.0f + 0.02f * i, 0, 0, 1.0f));
      autopilot->send(attitude(0, 0, 0.25f));
      autopilot->send(range(static_cast<std::uint16_t>(2000 - 2 * i)));
      std::this_thread::sleep_for(20ms);
    }
  });
  Frame frame;
  int with_state = 0, without_after_stop = 0;
  const auto sender_end = Clock::now() + 2s;
  double last_height = 1e9;
  bool sender_done = false;
  for (int i = 0; i < 55; ++i) {
    const Status s = readFrame(*source, frame, 3000ms);
    ASSERT_TRUE(s.isOk()) << s.message();
    EXPECT_NEAR(frame.capture_steady_s, nowS(), 0.5);
    EXPECT_EQ(frame.time_s, frame.capture_steady_s);
    EXPECT_EQ(frame.image_bgr.type(), CV_8UC3);
    EXPECT_TRUE(frame.intrinsics.isValid());
    if (frame.vehicle.valid) {
      ++with_state;
      EXPECT_NEAR(frame.vehicle.position_m.x, 3.0, 1e-5);
      EXPECT_NEAR(frame.vehicle.position_m.y, -4.0, 1e-5);
      ASSERT_TRUE(frame.rangefinder_altitude_m);
      EXPECT_EQ(frame.vehicle.position_m.z, *frame.rangefinder_altitude_m);
      EXPECT_LE(*frame.rangefinder_altitude_m, 20.0 + 1e-9);
      EXPECT_GE(*frame.rangefinder_altitude_m, 19.2 - 1e-9);
      EXPECT_LE(*frame.rangefinder_altitude_m, last_height + 1e-9);  // descending
      last_height = *frame.rangefinder_altitude_m;
      EXPECT_NEAR(frame.vehicle.velocity_mps.z, -1.0, 1e-6);
      EXPECT_NEAR(frame.vehicle.yaw_rad, 0.25 + kPi / 2, 1e-6);
    }
    if (!sender_done && Clock::now() > sender_end - 1s) {
      sender.join();
      sender_done = true;
    }
    if (sender_done && !frame.vehicle.valid && !frame.rangefinder_altitude_m) ++without_after_stop;
  }
  stop = true;
  if (!sender_done) sender.join();
  EXPECT_GE(with_state, 10);
  EXPECT_GE(without_after_stop, 5) << "stale telemetry must leave frames without vehicle state";
}

// With signing_key_file only the signed autopilot's telemetry reaches the frames: an unsigned
// sender on the same port (another vehicle, or someone spoofing one) is dropped and counted.
TEST(LiveSource, WithSigningOnlySignedTelemetryIsUsed) {
  const std::string dir = tempDir("signed");
  const std::string video = writeVideo(dir, 40, 30.0);
  const std::string key_file = dir + "/key.hex";
  std::ofstream(key_file) << "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad\n";  // sha256("abc")
  std::filesystem::permissions(key_file, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
  ml::LinkOptions signed_options;  // the source's: the test shares its link
  signed_options.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("abc"), 0, false};
  auto listen = ml::Link::open("udpin:127.0.0.1:0", signed_options);
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live", {{"video_file", video}, {"fx_px", 200.0}, {"endpoint", std::string("udpin:127.0.0.1:0")},
                               {"signing_key_file", key_file}});
  ml::LinkOptions autopilot_options;
  autopilot_options.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("abc"), 1, false};
  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(listen->localPort()), autopilot_options);
  auto spoofer = ml::Link::open("udpout:localhost:" + std::to_string(listen->localPort()));
  std::atomic<bool> stop{false};
  std::thread sender([&] {
    for (int i = 0; i < 100 && !stop; ++i) {
      autopilot->send(position(3.0f, -4.0f, -20.0f, 0, 0, 0));
      autopilot->send(attitude(0, 0, 0.25f));
      autopilot->send(range(2000));
      spoofer->send(position(99.0f, 99.0f, -5.0f, 0, 0, 0));
      spoofer->send(attitude(0, 0, 1.0f));
      spoofer->send(range(500));
      std::this_thread::sleep_for(20ms);
    }
  });
  Frame frame;
  int with_state = 0;
  for (int i = 0; i < 30; ++i) {
    const Status s = readFrame(*source, frame, 3000ms);
    ASSERT_TRUE(s.isOk()) << s.message();
    if (!frame.vehicle.valid) continue;
    ++with_state;
    EXPECT_NEAR(frame.vehicle.position_m.x, 3.0, 1e-5);
    ASSERT_TRUE(frame.rangefinder_altitude_m);
    EXPECT_NEAR(*frame.rangefinder_altitude_m, 20.0, 1e-6);
  }
  stop = true;
  sender.join();
  EXPECT_GE(with_state, 10);
  const ml::ParserStats heard = listen->stats().parser;
  EXPECT_GE(heard.unsigned_rejected, 30u);
  EXPECT_GE(heard.signed_verified, 30u);
  try {
    safeland::testing::StageHarness::create<SourceStage>(
        "safeland.source.live", {{"video_file", video}, {"fx_px", 200.0}, {"signing_key_file", dir + "/none.hex"}});
    ADD_FAILURE() << "a missing key file accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("parameter 'signing_key_file'"));
  }
}

// node-mavlink (an independent implementation) plays the autopilot: a scripted descent.
TEST(LiveSource, TelemetryFromNodeMavlinkMatchesTheScript) {
  if (const std::string why = safeland::mavlink::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("node");
  const std::string video = writeVideo(dir, 120, 30.0);
  auto listen = ml::Link::open("udpin:127.0.0.1:0");
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live", {{"video_file", video}, {"fx_px", 200.0}, {"endpoint", std::string("udpin:127.0.0.1:0")},
                               {"stats_file", dir + "/live.json"}});
  // 1.2 s at 50 Hz: north 12, east -7, NED down -30 + 0.8 t (sinking 0.8 m/s), yaw -2.0 rad, and the
  // range finder 30 m - 0.8 t in cm.
  json script = json::array();
  for (int i = 0; i < 60; ++i) {
    const int t_ms = 20 * i;
    if (i % 25 == 0)
      script.push_back({{"at_ms", t_ms}, {"name", "HEARTBEAT"}, {"fields", {{"type", 2}, {"autopilot", 12}, {"mavlink_version", 3}}}});
    script.push_back({{"at_ms", t_ms}, {"name", "LOCAL_POSITION_NED"},
                      {"fields", {{"time_boot_ms", t_ms}, {"x", 12.0}, {"y", -7.0}, {"z", -30.0 + 0.0008 * t_ms}, {"vx", 0.0}, {"vy", 0.0}, {"vz", 0.8}}}});
    script.push_back({{"at_ms", t_ms}, {"name", "ATTITUDE"}, {"fields", {{"time_boot_ms", t_ms}, {"yaw", -2.0}}}});
    script.push_back({{"at_ms", t_ms}, {"name", "DISTANCE_SENSOR"},
                      {"fields", {{"time_boot_ms", t_ms}, {"min_distance", 20}, {"max_distance", 4000},
                                  {"current_distance", 3000 - (8 * t_ms) / 100}, {"orientation", 25}}}});
  }
  std::ofstream(dir + "/script.json") << script.dump();
  const std::string command = findInPath("node") + " " + (kPeerDir / "send.js").string() + " --port " +
                              std::to_string(listen->localPort()) + " " + dir + "/script.json > " + dir + "/send.out 2>&1";
  Frame frame;
  ASSERT_TRUE(readFrame(*source, frame, 3000ms).isOk());  // the camera runs before telemetry starts
  EXPECT_FALSE(frame.vehicle.valid);
  int rc = -1;
  std::thread node([&] { rc = std::system(command.c_str()); });
  int with_state = 0, stale = 0;
  bool node_done = false;
  double last_height = 1e9;
  for (int i = 0; i < 110; ++i) {
    const Status s = readFrame(*source, frame, 3000ms);
    if (s.isEndOfStream()) break;
    ASSERT_TRUE(s.isOk()) << s.message();
    if (frame.vehicle.valid) {
      ++with_state;
      EXPECT_NEAR(frame.vehicle.position_m.x, 12.0, 1e-5);
      EXPECT_NEAR(frame.vehicle.position_m.y, -7.0, 1e-5);
      ASSERT_TRUE(frame.rangefinder_altitude_m);
      EXPECT_GE(*frame.rangefinder_altitude_m, 30.0 - 0.0008 * 1180 - 0.011);
      EXPECT_LE(*frame.rangefinder_altitude_m, 30.0);
      EXPECT_LE(*frame.rangefinder_altitude_m, last_height + 1e-9);
      last_height = *frame.rangefinder_altitude_m;
      EXPECT_EQ(frame.vehicle.position_m.z, *frame.rangefinder_altitude_m);
      EXPECT_NEAR(frame.vehicle.velocity_mps.z, -0.8, 1e-6);
      EXPECT_NEAR(frame.vehicle.yaw_rad, -2.0 + kPi / 2, 1e-6);
    }
    if (!node_done) {
      std::ifstream out(dir + "/send.out");
      std::string text((std::istreambuf_iterator<char>(out)), std::istreambuf_iterator<char>());
      if (text.find("\"sent\"") != std::string::npos) {
        node.join();
        node_done = true;
        std::this_thread::sleep_for(600ms);  // beyond telemetry_max_age_s
        continue;
      }
    }
    if (node_done) {
      EXPECT_FALSE(frame.vehicle.valid) << "stale telemetry gave a vehicle state";
      EXPECT_FALSE(frame.rangefinder_altitude_m);
      ++stale;
    }
  }
  if (!node_done) node.join();
  EXPECT_EQ(rc, 0);
  std::ifstream out(dir + "/send.out");
  std::string text((std::istreambuf_iterator<char>(out)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("\"sent\":" + std::to_string(script.size())));
  EXPECT_GE(with_state, 15);
  EXPECT_GE(stale, 1);
  EXPECT_EQ(listen->stats().parser.bad_crc, 0u);
  // send.js does not answer TIMESYNC: every frame's telemetry was timed by arrival, and the stats say why.
  source.reset();
  std::ifstream stats_in(dir + "/live.json");
  const json stats = json::parse(stats_in);
  EXPECT_EQ(stats.at("frames_autopilot_time").get<int>(), 0);
  EXPECT_GE(stats.at("frames_arrival_time").get<int>(), with_state);
  EXPECT_THAT(stats.at("arrival_time_reason").get<std::string>(), HasSubstr("no TIMESYNC answer"));
  EXPECT_GE(stats.at("link").at("timesync").at("requests_sent").get<int>(), 1);
}

// node-mavlink plays an autopilot whose clock runs 123456.789 ms ahead of ours, stamps its samples
// 40 ms before sending them, adds +-1 ms of noise to its TIMESYNC answers and sends every 7th one
// 30 ms late. The offset must be estimated within 3 ms (each accepted answer is within half its
// round trip, at most 5 ms, of the truth, and the filter averages; loopback round trips are well
// under 1 ms), the late answers rejected, and the telemetry interpolated at the frame's time by the
// autopilot's own sample times: x = 1 m/s x its time, so the error in x is the error in time. By
// arrival times it would be 40 ms (plus the transport) late.
TEST(LiveSource, TimesyncWithNodeMavlinkPutsTheAutopilotsSampleTimesOnOurClock) {
  if (const std::string why = safeland::mavlink::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("timesync");
  const std::string video = writeVideo(dir, 150, 30.0);
  auto listen = ml::Link::open("udpin:127.0.0.1:0");
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live", {{"video_file", video}, {"fx_px", 200.0}, {"endpoint", std::string("udpin:127.0.0.1:0")},
                               {"timesync_hz", 20.0}, {"camera_latency_s", 0.1}, {"stats_file", dir + "/live.json"}});
  Frame frame;
  ASSERT_TRUE(readFrame(*source, frame, 3000ms).isOk());  // opens the link with TIMESYNC
  const double offset_ms = 123456.789;
  const std::string command = findInPath("node") + " " + (kPeerDir / "autopilot.js").string() + " --port " +
                              std::to_string(listen->localPort()) + " --offset-ms 123456.789 --jitter-ms 1 --delay-ms 40 --slow-every 7 --duration-ms 4500 > " +
                              dir + "/autopilot.out 2>&1";
  int rc = -1;
  std::thread node([&] { rc = std::system(command.c_str()); });
  std::vector<double> errors_m;
  double boot_ms0 = NAN;
  for (int i = 0; i < 140; ++i) {
    const bool synced_before = listen->timeSync().valid;
    const Status s = readFrame(*source, frame, 3000ms);
    if (s.isEndOfStream()) break;
    ASSERT_TRUE(s.isOk()) << s.message();
    if (std::isnan(boot_ms0)) {
      std::ifstream out(dir + "/autopilot.out");
      std::string line;
      if (std::getline(out, line) && line.find("boot_ms0") != std::string::npos) boot_ms0 = json::parse(line).at("boot_ms0").get<double>();
    }
    if (!synced_before || !frame.vehicle.valid || std::isnan(boot_ms0)) continue;
    const double expected_m = (frame.capture_steady_s * 1e3 + offset_ms - boot_ms0) / 1e3;
    errors_m.push_back(frame.vehicle.position_m.x - expected_m);
  }
  node.join();
  ASSERT_EQ(rc, 0);
  const ml::TimeSyncStatus sync = listen->timeSync();
  ASSERT_TRUE(sync.valid || sync.accepted > 0) << sync.reason;
  EXPECT_NEAR(sync.offset_ns * 1e-6, offset_ms, 3.0) << "min rtt " << sync.min_rtt_s * 1e3 << " ms";
  EXPECT_GE(sync.rejected_rtt, 1u) << "the late answers";
  EXPECT_LT(sync.min_rtt_s, 0.005);
  ASSERT_GE(errors_m.size(), 30u);
  std::sort(errors_m.begin(), errors_m.end());
  const double median_m = errors_m[errors_m.size() / 2];
  std::printf("TIMESYNC: offset error %.3f ms (min rtt %.2f ms, %llu accepted, %llu rejected by rtt); x error at frame time: "
              "median %.2f mm, range %.2f .. %.2f mm over %zu frames\n",
              sync.offset_ns * 1e-6 - offset_ms, sync.min_rtt_s * 1e3, static_cast<unsigned long long>(sync.accepted),
              static_cast<unsigned long long>(sync.rejected_rtt), median_m * 1e3, errors_m.front() * 1e3, errors_m.back() * 1e3,
              errors_m.size());
  EXPECT_NEAR(median_m, 0.0, 0.003) << "median error of x at the frame's time (1 m/s: m = s)";
  // Nearly every frame within 10 mm (10 ms). Not every one: on a loaded machine the peer's samples
  // and our reads are scheduled late now and then, and a frame whose newest sample has not arrived
  // yet is off by that delay (one frame of 124 at -37.8 mm in a CI run beside a sanitizer build,
  // with the offset itself 0.12 ms off and the median 0.08 mm). Timing by arrival instead of by the
  // autopilot's clock would put every frame 40 mm off, which this still fails.
  int within_10mm = 0;
  for (double e : errors_m) within_10mm += std::abs(e) < 0.010;
  EXPECT_GE(within_10mm, 0.95 * errors_m.size()) << "range " << errors_m.front() * 1e3 << " .. " << errors_m.back() * 1e3 << " mm";
  EXPECT_LT(std::abs(errors_m.front()), 0.100) << "no frame a tenth of a second off";
  EXPECT_LT(std::abs(errors_m.back()), 0.100) << "no frame a tenth of a second off";

  source.reset();
  std::ifstream stats_in(dir + "/live.json");
  const json stats = json::parse(stats_in);
  EXPECT_GE(stats.at("frames_autopilot_time").get<int>(), static_cast<int>(errors_m.size()));
  EXPECT_EQ(stats.at("samples_implausible_time").get<int>(), 0);
  EXPECT_TRUE(stats.at("link").at("timesync").at("valid").get<bool>());
  // The autopilot's side: our answers to its requests put our clock 123456.789 ms behind its own.
  std::ifstream out(dir + "/autopilot.out");
  std::string line, last;
  while (std::getline(out, line)) last = line;
  const json summary = json::parse(last);
  EXPECT_GE(summary.at("answers_heard").get<int>(), 5);
  EXPECT_NEAR(summary.at("peer_offset_ms_median").get<double>(), -offset_ms, 3.0);
  EXPECT_GE(sync.requests_answered, 5u);
}

// A GStreamer pipeline as the camera; it ends after 12 buffers, and is reopened.
TEST(LiveSource, GstreamerCameraDeliversFramesAndIsReopenedWhenItStops) {
  if (const std::string why = gstreamerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("gst");
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live",
      {{"camera", std::string("videotestsrc num-buffers=12 ! video/x-raw,width=320,height=240,framerate=30/1 ! videoconvert ! appsink")},
       {"fx_px", 300.0}, {"endpoint", std::string("")}, {"reopen_backoff_s", 0.1}, {"stats_file", dir + "/live.json"}});
  Frame frame;
  int frames = 0, not_ready = 0;
  double last_time = -1;
  const auto end = Clock::now() + 15s;
  while (frames < 30 && Clock::now() < end) {
    const Status s = readFrame(*source, frame, 5000ms, &not_ready);
    ASSERT_TRUE(s.isOk()) << s.message();
    ++frames;
    EXPECT_EQ(frame.image_bgr.cols, 320);
    EXPECT_EQ(frame.image_bgr.rows, 240);
    EXPECT_EQ(frame.image_bgr.type(), CV_8UC3);
    EXPECT_EQ(frame.intrinsics.width_px, 320);
    EXPECT_EQ(frame.intrinsics.fx_px, 300.0);
    EXPECT_EQ(frame.intrinsics.cx_px, 159.5);
    EXPECT_GT(frame.time_s, last_time);
    EXPECT_NEAR(frame.capture_steady_s, nowS(), 0.5);
    EXPECT_FALSE(frame.vehicle.valid);
    last_time = frame.time_s;
  }
  EXPECT_EQ(frames, 30) << "more frames than one pipeline run gives: the camera was reopened";
  EXPECT_GT(not_ready, 0) << "\"no frame yet\" while the camera was reopened";
  source.reset();  // writes the stats file
  std::ifstream in(dir + "/live.json");
  ASSERT_TRUE(in.good());
  const json stats = json::parse(in);
  EXPECT_GE(stats["reopens"].get<int>(), 2);
  EXPECT_GE(stats["opens"].get<int>(), 3);
  EXPECT_EQ(stats["frames_given"].get<int>(), 30);
}

TEST(LiveSource, CameraThatCannotOpenSaysNoFrameYetWithTheReason) {
  auto source = safeland::testing::StageHarness::create<SourceStage>(
      "safeland.source.live", {{"camera", std::string("/dev/video_safeland_missing")}, {"fx_px", 300.0},
                               {"endpoint", std::string("")}, {"frame_wait_s", 0.05}, {"reopen_backoff_s", 0.05}});
  Frame frame;
  GroundTruth truth;
  Status s;
  for (int i = 0; i < 20; ++i) s = source->read(frame, truth);
  EXPECT_TRUE(s.isNotReady()) << s.codeName() << ": " << s.message();
  EXPECT_THAT(s.message(), HasSubstr("/dev/video_safeland_missing"));
  EXPECT_THAT(s.message(), HasSubstr("not open"));
}

// stats_file: a missing folder, a folder, or a planted symbolic link are refused at configure,
// naming the parameter; a good one is written whole (no ".partial" left) with the counters.
TEST(LiveSource, StatsFileIsCheckedAndWrittenWhole) {
  const std::string dir = tempDir("stats");
  auto make = [&](const std::string& stats) {
    return safeland::testing::StageHarness::create<SourceStage>(
        "safeland.source.live", {{"camera", std::string("/dev/video_safeland_missing")}, {"fx_px", 300.0},
                                 {"endpoint", std::string("")}, {"frame_wait_s", 0.01}, {"stats_file", stats}});
  };
  auto refused = [&](const std::string& stats, const std::string& why) {
    try {
      make(stats);
      ADD_FAILURE() << stats << " accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_THAT(e.what(), HasSubstr("'stats_file'"));
      EXPECT_THAT(e.what(), HasSubstr(why));
    }
  };
  refused(dir + "/no_such_folder/live.json", "does not exist");
  refused(dir, "is a folder");
  const fs::path victim = fs::path(dir) / "victim.txt";
  std::ofstream(victim) << "keep";
  fs::create_symlink(victim, fs::path(dir) / "planted.json");
  refused(dir + "/planted.json", "symbolic link");

  int reads = 0;
  {
    auto source = make(dir + "/live.json");
    Frame frame;
    GroundTruth truth;
    Status s;
    const auto end = Clock::now() + 5s;
    do {  // until the camera has failed to open at least once
      s = source->read(frame, truth);
      ++reads;
    } while (s.message().find("not open") == std::string::npos && Clock::now() < end);
    ASSERT_TRUE(s.isNotReady()) << s.message();
    ASSERT_GE(reads, 1);
    source->reset();  // stops the capture thread and writes the file
  }
  std::ifstream in(dir + "/live.json");
  ASSERT_TRUE(in) << "no stats file";
  const json j = json::parse(in);
  EXPECT_EQ(j.at("camera"), "/dev/video_safeland_missing");
  EXPECT_EQ(j.at("not_ready").get<int>(), reads);
  EXPECT_GE(j.at("open_failures").get<int>(), 1);
  EXPECT_FALSE(fs::exists(dir + "/live.json.partial"));
  std::ifstream kept(victim);
  std::string text;
  kept >> text;
  EXPECT_EQ(text, "keep");
}

// ---- end to end -----------------------------------------------------------------------------------------

// A live pipeline without a simulator: the camera is a videotestsrc, the vehicle state arrives only
// over MAVLink (a second Link plays the autopilot over real sockets), the MAVLink sink sends to a
// third Link that reads it back. The decision must never be a landing state on a frame without
// fresh telemetry, and LANDING_TARGET and setpoints must come out.
TEST(LiveEndToEnd, VehicleStateOnlyThroughMavlinkAndTheSinkOutputReadBack) {
  if (const std::string why = gstreamerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("e2e");
  auto source_link = ml::Link::open("udpin:127.0.0.1:0");
  auto ground_station = ml::Link::open("udpin:0.0.0.0:0");  // reads what the sink sends
  const std::string yaml = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.live
    params:
      camera: "videotestsrc pattern=smpte ! video/x-raw,width=320,height=240,framerate=30/1 ! videoconvert ! appsink"
      fx_px: 300
      endpoint: "udpin:127.0.0.1:0"
      telemetry_max_age_s: 0.3
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  mission:
    plugin: safeland.decision.reactive
    params: {require_tracks: false, confirm_frames: 2, min_zone_area_m2: 0.5}
    inputs: {frame: camera.frame, zones: zones.zones}
  log:
    plugin: safeland.sink.jsonl
  autopilot:
    plugin: safeland.sink.mavlink
    params:
      endpoint: "udpout:127.0.0.1:)" + std::to_string(ground_station->localPort()) + R"("
      guided: true
      landing_target: both
)";
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, dir + "/live.yaml", LoadOptions{}, errors);
  ASSERT_TRUE(pipeline) << (errors.empty() ? "" : errors[0].format());

  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(source_link->localPort()));
  std::atomic<bool> stop_telemetry{false};
  std::thread telemetry([&] {  // 2.5 s of a vehicle 8 m up, descending slowly; then silence
    const auto start = Clock::now();
    for (int i = 0; Clock::now() - start < 2500ms && !stop_telemetry; ++i) {
      ml::Heartbeat hb;
      hb.type = 2, hb.autopilot = 12;
      if (i % 25 == 0) autopilot->send(hb);
      autopilot->send(position(0.0f, 0.0f, -8.0f + 0.002f * i, 0, 0, 0.1f));
      autopilot->send(attitude(0, 0, 0));
      autopilot->send(range(static_cast<std::uint16_t>(800 - i / 5)));
      std::this_thread::sleep_for(20ms);
    }
  });
  std::atomic<bool> stop_run{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(4000ms);
    stop_run = true;
  });
  RunOptions options;
  options.output_dir = dir + "/out";
  options.stop_requested = &stop_run;
  const RunSummary summary = runPipeline(*pipeline, options);
  stop_telemetry = true;
  telemetry.join();
  stopper.join();
  pipeline.reset();
  std::this_thread::sleep_for(100ms);

  EXPECT_TRUE(summary.interrupted) << summary.stop_reason;
  EXPECT_GE(summary.frames, 60);
  EXPECT_EQ(summary.latency_frames, summary.frames);
  // Latency is measured, not asserted here: build/bin/live_source_bench.
  EXPECT_GT(summary.capture_to_send_p50_ms, 0.0);

  std::ifstream frames(options.output_dir + "/frames.jsonl");
  std::string line;
  int with_vehicle = 0, without_vehicle = 0, landing_without_vehicle = 0, targets = 0;
  while (std::getline(frames, line)) {
    const json j = json::parse(line);
    const json& frame = j["streams"]["camera.frame"];
    const json& decision = j["streams"]["mission.decision"];
    ASSERT_TRUE(decision["valid"].get<bool>());
    const bool vehicle = frame["valid"].get<bool>() && !frame["value"]["vehicle"].is_null();  // null: no vehicle state
    vehicle ? ++with_vehicle : ++without_vehicle;
    const std::string state = decision["value"]["state"];
    if (!vehicle && (state == "descend" || state == "landed")) ++landing_without_vehicle;
    if (!decision["value"]["target"].is_null()) ++targets;
  }
  EXPECT_GE(with_vehicle, 20);
  EXPECT_GE(without_vehicle, 20) << "the telemetry stopped 1.5 s before the end";
  EXPECT_EQ(landing_without_vehicle, 0);

  // What the sink sent, as the ground station heard it.
  const ml::LinkStats heard = ground_station->stats();
  EXPECT_GT(heard.parser.messages, 0u);
  EXPECT_EQ(heard.parser.bad_crc, 0u);
  EXPECT_TRUE(ground_station->latest<ml::SetPositionTargetLocalNed>()) << "no setpoint streamed";
  EXPECT_TRUE(ground_station->latest<ml::Heartbeat>());
  EXPECT_TRUE(ground_station->latest<ml::StatusText>());
  if (targets > 0) {
    const auto lt = ground_station->latest<ml::LandingTarget>();
    ASSERT_TRUE(lt) << "decisions with a target but no LANDING_TARGET";
    EXPECT_GT(lt->message.time_usec, 0u);
  } else {
    ADD_FAILURE() << "the decision never chose a target on the videotestsrc image";
  }
  std::ifstream summary_file(options.output_dir + "/summary.json");
  const json s = json::parse(summary_file);
  EXPECT_TRUE(s.contains("latency"));
}

}  // namespace
