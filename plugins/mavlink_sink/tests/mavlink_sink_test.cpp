// safeland.sink.mavlink without node: what goes into the messages, and the sink heard by a second
// safeland Link on UDP loopback (port chosen by the system).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <safeland/camera_model.hpp>
#include <safeland/json.hpp>
#include <safeland/mavlink/link.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "convert.hpp"
#include "records.hpp"

namespace {

using namespace safeland;
using namespace safeland::mavlink_sink;
using namespace std::chrono_literals;
using ::testing::HasSubstr;

std::string configureError(const std::map<std::string, ParamValue>& params) {
  try {
    safeland::testing::StageHarness::create<SinkStage>("safeland.sink.mavlink", params);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(MavlinkSinkConvert, TypeMasksAreTheDocumentedOnes) {
  EXPECT_EQ(kMaskPosition, 3576);  // 0b110111111000: x, y, z used
  EXPECT_EQ(kMaskVelocity, 3527);  // 0b110111000111: vx, vy, vz used
}

TEST(MavlinkSinkConvert, StatusTextIsCutTo50BytesOutsideUtf8Sequences) {
  const std::string ascii(60, 'a');
  EXPECT_EQ(cutUtf8(ascii, 50).size(), 50u);
  const std::string accented = std::string(49, 'a') + "\xC3\xA9" + "b";  // "é" would straddle byte 50
  EXPECT_EQ(cutUtf8(accented, 50), std::string(49, 'a'));
  EXPECT_EQ(cutUtf8("short", 50), "short");
  const auto m = statusText(kSeverityWarning, ascii);
  EXPECT_EQ(mavlink::fixedString(m.text), std::string(50, 'a'));
  EXPECT_EQ(severityFor(MissionState::kAbort), kSeverityWarning);
  EXPECT_EQ(severityFor(MissionState::kHold), kSeverityNotice);
  EXPECT_EQ(severityFor(MissionState::kDescend), kSeverityInfo);
}

TEST(MavlinkSinkConvert, ImageAnglesFollowTheCameraMount) {
  Frame f = mavlink_sink::testing::cameraFrame();
  LandingZone z;
  z.center_px = {f.intrinsics.cx_px + 50.0, f.intrinsics.cy_px - 100.0};  // right of and above the centre
  z.radius_px = 25.0;
  const double pi = std::acos(-1.0);
  // Image top at the nose (90 deg): angle_x is the image's x angle, angle_y its y angle.
  const auto a = imageAngles(z, f, pi / 2);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->angle_x_rad, std::atan(0.1), 1e-12);
  EXPECT_NEAR(a->angle_y_rad, std::atan(-0.2), 1e-12);
  EXPECT_NEAR(a->distance_m, 20.0 * std::sqrt(1.0 + 0.01 + 0.04), 1e-12);
  EXPECT_NEAR(a->size_x_rad, 2.0 * std::atan(0.05), 1e-12);
  // Image right at the nose (0 deg): a pixel right of the centre is ahead (angle_y negative).
  const auto b = imageAngles(z, f, 0.0);
  EXPECT_NEAR(b->angle_x_rad, std::atan(-0.2), 1e-12);
  EXPECT_NEAR(b->angle_y_rad, std::atan(-0.1), 1e-12);
  f.intrinsics.fx_px = 0.0;
  EXPECT_FALSE(imageAngles(z, f, pi / 2));
}

TEST(MavlinkSinkConvert, GroundFrameAgreesWithCameraModel) {
  // Nose north (NED yaw 0), camera image top at the nose: a pixel right of the centre is east of
  // the vehicle, one below it south, when CameraModel uses the ground yaw of the transform.
  const mavlink::GroundFrame g;
  const CameraModel camera(makeIntrinsics(640, 480, 500.0));
  VehicleState v;
  v.valid = true;
  v.yaw_rad = g.yawToGround(0.0);
  const Vec2 right = camera.pixelToGround({camera.intrinsics().cx_px + 100, camera.intrinsics().cy_px}, 20.0, v);
  EXPECT_NEAR(right.x, 0.0, 1e-9);  // north
  EXPECT_NEAR(right.y, 4.0, 1e-9);  // east
  const Vec2 below = camera.pixelToGround({camera.intrinsics().cx_px, camera.intrinsics().cy_px + 100}, 20.0, v);
  EXPECT_NEAR(below.x, -4.0, 1e-9);  // south
  EXPECT_NEAR(below.y, 0.0, 1e-9);
  // The same pixels as ArduPilot angles: right of the vehicle, and behind it.
  LandingZone z;
  z.center_px = {camera.intrinsics().cx_px + 100, camera.intrinsics().cy_px + 100};
  Frame f = mavlink_sink::testing::cameraFrame();
  const auto a = imageAngles(z, f, g.camera_yaw_rad);
  EXPECT_GT(a->angle_x_rad, 0.0);
  EXPECT_GT(a->angle_y_rad, 0.0);
}

TEST(MavlinkSinkConvert, SetpointsInNed) {
  mavlink::GroundFrame g;
  g.ground_down_m = 2.0;
  Setpoint p;
  p.mode = SetpointMode::kPosition;
  p.position_m = {10.0, 5.0, 20.0};
  std::string why;
  auto m = setpointMessage(p, g, &why);
  EXPECT_EQ(m.type_mask, kMaskPosition);
  EXPECT_EQ(m.x, 10.0f);
  EXPECT_EQ(m.y, 5.0f);
  EXPECT_EQ(m.z, -18.0f);  // 20 m above a ground 2 m below the origin
  EXPECT_EQ(m.coordinate_frame, kMavFrameLocalNed);
  EXPECT_TRUE(why.empty());
  m = setpointMessage(p, std::nullopt, &why);
  EXPECT_EQ(m.type_mask, kMaskVelocity);
  EXPECT_EQ(m.vx, 0.0f);
  EXPECT_THAT(why, HasSubstr("zero velocity"));
  Setpoint v;
  v.mode = SetpointMode::kVelocity;
  v.velocity_mps = {0.5, -0.25, -1.5};  // descending 1.5 m/s
  m = setpointMessage(v, std::nullopt, nullptr);
  EXPECT_EQ(m.type_mask, kMaskVelocity);
  EXPECT_EQ(m.vx, 0.5f);
  EXPECT_EQ(m.vy, -0.25f);
  EXPECT_EQ(m.vz, 1.5f);  // NED: down positive
  why.clear();
  m = setpointMessage(Setpoint{}, g, &why);
  EXPECT_EQ(m.type_mask, kMaskVelocity);
  EXPECT_THAT(why, HasSubstr("setpoint none"));
}

TEST(MavlinkSink, BadEndpointIsAConfigurationError) {
  EXPECT_THAT(configureError({{"send_setup_signing", true}}),
              HasSubstr("parameter 'send_setup_signing': needs 'signing_key_file'"));
  EXPECT_THAT(configureError({{"endpoint", std::string("udpout:[::1:14550")}}),
              HasSubstr("parameter 'endpoint': MAVLink endpoint 'udpout:[::1:14550': the IPv6 address has no closing ']'"));
  EXPECT_THAT(configureError({{"endpoint", std::string("udp:1.2.3.4:5")}}), HasSubstr("parameter 'endpoint': MAVLink endpoint 'udp:1.2.3.4:5': unknown kind 'udp'"));
  EXPECT_THAT(configureError({{"landing_target", std::string("px4")}}), HasSubstr("landing_target"));
  EXPECT_THAT(configureError({{"stats_file", std::string("../x.json")}}), HasSubstr("leaves the output directory"));
  EXPECT_THAT(configureError({{"signing_key_file", std::string("/nonexistent/key.hex")}}),
              HasSubstr("parameter 'signing_key_file': MAVLink signing key file '/nonexistent/key.hex'"));
}

TEST(MavlinkSink, MissingDecisionHoldsAndSaysWhyWithoutALandingTarget) {
  auto peer = mavlink::Link::open("udpin:127.0.0.1:0");
  std::mutex m;
  std::vector<mavlink::Received> got;
  peer->addListener([&](const mavlink::Received& r, const mavlink::ReceiveTime&) {
    std::lock_guard<std::mutex> lock(m);
    got.push_back(r);
  });
  auto sink = safeland::testing::StageHarness::create<SinkStage>(
      "safeland.sink.mavlink", {{"endpoint", "udpout:127.0.0.1:" + std::to_string(peer->localPort())},
                                {"guided", true},
                                {"heartbeat_hz", 10.0},
                                {"setpoint_hz", 20.0}});
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / ("mavlink_sink_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(sink->open({"p.yaml", dir.string()}).isOk());
  mavlink_sink::testing::Step step;
  step.frame = mavlink_sink::testing::cameraFrame();
  step.decision_valid = false;
  step.decision_error = "decision stage failed";
  ASSERT_TRUE(sink->write(step.build(1, 0.1)).isOk());
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(sink->close({}).isOk());
  std::this_thread::sleep_for(50ms);

  std::lock_guard<std::mutex> lock(m);
  int heartbeats = 0, setpoints = 0, targets = 0;
  std::vector<std::string> texts;
  for (const auto& r : got) {
    if (const auto* hb = std::get_if<mavlink::Heartbeat>(&r.message)) {
      ++heartbeats;
      EXPECT_EQ(hb->type, 18);
      EXPECT_EQ(hb->autopilot, 8);
      EXPECT_EQ(r.header.compid, 191);
    } else if (const auto* sp = std::get_if<mavlink::SetPositionTargetLocalNed>(&r.message)) {
      ++setpoints;
      EXPECT_EQ(sp->type_mask, kMaskVelocity);
      EXPECT_EQ(sp->vx, 0.0f);
      EXPECT_EQ(sp->vz, 0.0f);
    } else if (std::holds_alternative<mavlink::LandingTarget>(r.message)) {
      ++targets;
    } else if (const auto* st = std::get_if<mavlink::StatusText>(&r.message)) {
      texts.push_back(mavlink::fixedString(st->text));
    }
  }
  EXPECT_GE(heartbeats, 2);
  EXPECT_GE(setpoints, 4);  // 20 Hz for 0.3 s: the hold is streamed, never silent
  EXPECT_EQ(targets, 0);
  ASSERT_GE(texts.size(), 3u);
  EXPECT_EQ(texts[0], "safeland guided: holding until the first decision");
  EXPECT_EQ(texts[1], cutUtf8("no decision, holding: decision mission.decision invalid: decision stage failed", 50));
  EXPECT_THAT(texts.back(), HasSubstr("setpoints end"));

  // The stats file counts what was sent.
  std::ifstream in(dir / "mavlink_sink.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["sent"]["STATUSTEXT"].get<int>(), static_cast<int>(texts.size()));
  EXPECT_EQ(j["sent"]["SET_POSITION_TARGET_LOCAL_NED"].get<int>(), setpoints);
  EXPECT_EQ(j["sent"]["HEARTBEAT"].get<int>(), heartbeats);
  EXPECT_FALSE(j["sent"].contains("LANDING_TARGET"));
  EXPECT_EQ(j["link"]["send_errors"].get<int>(), 0);
  EXPECT_TRUE(j["autopilot"].is_null());  // the peer is a plain Link: no autopilot heartbeat
  std::filesystem::remove_all(dir);
}

// landing_target: angles (ArduPilot) sends MAV_FRAME_BODY_FRD, the only body frame ArduPilot's
// MAVLink precision landing accepts besides LOCAL_FRD, with the angles and position_valid 0.
TEST(MavlinkSink, AngleFormIsInTheBodyFrame) {
  auto peer = mavlink::Link::open("udpin:127.0.0.1:0");
  std::mutex m;
  std::vector<mavlink::LandingTarget> got;
  peer->addListener([&](const mavlink::Received& r, const mavlink::ReceiveTime&) {
    std::lock_guard<std::mutex> lock(m);
    if (const auto* lt = std::get_if<mavlink::LandingTarget>(&r.message)) got.push_back(*lt);
  });
  auto sink = safeland::testing::StageHarness::create<SinkStage>(
      "safeland.sink.mavlink", {{"endpoint", "udpout:127.0.0.1:" + std::to_string(peer->localPort())},
                                {"landing_target", std::string("angles")}});
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / ("mavlink_sink_angles_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(sink->open({"p.yaml", dir.string()}).isOk());
  mavlink_sink::testing::Step step;
  step.frame = mavlink_sink::testing::cameraFrame();
  step.decision.has_target = true;
  step.decision.target.id = 2;
  step.decision.target.center_px = {400.0, 300.0};
  step.decision.target.radius_px = 40.0;
  ASSERT_TRUE(sink->write(step.build(1, 0.1)).isOk());
  std::this_thread::sleep_for(100ms);
  ASSERT_TRUE(sink->close({}).isOk());
  std::this_thread::sleep_for(50ms);
  std::lock_guard<std::mutex> lock(m);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].frame, 12);  // MAV_FRAME_BODY_FRD
  EXPECT_EQ(got[0].position_valid, 0);
  const CameraIntrinsics& k = step.frame.intrinsics;
  EXPECT_FLOAT_EQ(got[0].angle_x, static_cast<float>(std::atan((400.0 - k.cx_px) / k.fx_px)));
  EXPECT_FLOAT_EQ(got[0].angle_y, static_cast<float>(std::atan((300.0 - k.cy_px) / k.fy_px)));
  std::filesystem::remove_all(dir);
}
