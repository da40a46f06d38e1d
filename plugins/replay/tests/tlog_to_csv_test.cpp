// safeland tlog-to-csv: a scripted flight written as a .tlog by our encoder and by node-mavlink
// (tests/mavlink_peer/tlog.js, an independent encoder), with an OpenCV-written video or a frame
// folder; the tool's CSV is read back and checked against the script's truth, then replayed.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/mavlink/codec.hpp>
#include <safeland/mavlink/ground_frame.hpp>
#include <safeland/mavlink/node_peer.hpp>
#include <safeland/mavlink/signing.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "tlog.hpp"

namespace {

namespace fs = std::filesystem;
namespace ml = safeland::mavlink;
using nlohmann::json;
using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;
constexpr double kLogStartUnixS = 1766000000.0;  // 2025-12-17T19:33:20Z
constexpr double kRateHz = 20.0;
constexpr int kSamples = 101;  // 0 .. 5 s of flight

// The scripted flight, T seconds after the log's first record: descending at 1 m/s from 30 m over
// the ground while drifting north-east and turning.
double northM(double t) { return 2.0 + 0.5 * t; }
double eastM(double t) { return -3.0 + 0.25 * t; }
double downM(double t) { return -30.0 + t; }  // NED z: its origin is not the ground
double rangeM(double t) { return 30.0 - t; }  // the rangefinder: 30 m down to 25 m
double yawNedRad(double t) { return 0.1 * t; }

std::string tempDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("tlog_to_csv_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::uint64_t stampUs(double t) { return static_cast<std::uint64_t>(std::llround((kLogStartUnixS + t) * 1e6)); }

void appendRecord(std::vector<std::uint8_t>& out, std::uint64_t t_us, const std::vector<std::uint8_t>& frame) {
  for (int i = 7; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(t_us >> (8 * i)));
  out.insert(out.end(), frame.begin(), frame.end());
}

/// The flight as messages: (time from the log's start, message), in the order they are logged.
std::vector<std::pair<double, ml::Message>> flight() {
  std::vector<std::pair<double, ml::Message>> out;
  ml::Heartbeat hb;
  hb.type = 2, hb.autopilot = 12;
  out.push_back({0.0, hb});
  for (int i = 0; i < kSamples; ++i) {
    const double t = i / kRateHz;
    ml::LocalPositionNed p;
    p.time_boot_ms = static_cast<std::uint32_t>(1000 + 1000 * t);
    p.x = static_cast<float>(northM(t)), p.y = static_cast<float>(eastM(t)), p.z = static_cast<float>(downM(t));
    p.vx = 0.5f, p.vy = 0.25f, p.vz = 1.0f;
    out.push_back({t, p});
    // ATTITUDE logged a little later, as a real stream is; the range at the position's time (it is
    // whole centimetres, exact only at the 50 ms steps).
    const double ta = t + 0.001, tr = t;
    ml::Attitude a;
    a.time_boot_ms = p.time_boot_ms + 1;
    a.yaw = static_cast<float>(yawNedRad(ta));
    out.push_back({ta, a});
    ml::DistanceSensor d;
    d.time_boot_ms = p.time_boot_ms;
    d.current_distance = static_cast<std::uint16_t>(std::lround(rangeM(tr) * 100));
    d.min_distance = 20, d.max_distance = 4000, d.orientation = 25;
    out.push_back({tr, d});
  }
  return out;
}

/// The flight as a .tlog from our encoder, with what a real log also holds: frames of ids this
/// codec does not know (SYS_STATUS), a stretch of garbage and a record with a broken checksum.
std::string writeOwnTlog(const std::string& dir) {
  std::vector<std::uint8_t> bytes;
  ml::Encoder autopilot(1, 1);
  int index = 0;
  for (const auto& [t, m] : flight()) {
    appendRecord(bytes, stampUs(t), autopilot.encode(m));
    if (++index % 10 == 0) {
      std::uint8_t payload[31] = {1, 2, 3};
      std::uint8_t frame[ml::kMaxFrameLength];
      const std::size_t n = ml::encodeFrameV2(1, 124, payload, sizeof payload, 0, 1, 1, frame);  // SYS_STATUS
      appendRecord(bytes, stampUs(t), std::vector<std::uint8_t>(frame, frame + n));
    }
    if (index == 50) {  // garbage, as a logger writing over a broken link might
      for (int k = 0; k < 37; ++k) bytes.push_back(static_cast<std::uint8_t>(k * 37 + 0xFD));
    }
    if (index == 80) {  // a record whose frame has a wrong checksum: skipped
      ml::Heartbeat hb;
      std::vector<std::uint8_t> frame = autopilot.encode(hb);
      frame.back() ^= 0xFF;
      appendRecord(bytes, stampUs(t), frame);
    }
  }
  const std::string path = dir + "/own.tlog";
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return path;
}

std::string messageJson(double t, const ml::Message& m) {
  json j;
  j["t_us"] = std::to_string(stampUs(t));
  if (const auto* hb = std::get_if<ml::Heartbeat>(&m)) {
    j["name"] = "HEARTBEAT";
    j["fields"] = {{"type", hb->type}, {"autopilot", hb->autopilot}, {"mavlink_version", 3}};
  } else if (const auto* p = std::get_if<ml::LocalPositionNed>(&m)) {
    j["name"] = "LOCAL_POSITION_NED";
    j["fields"] = {{"time_boot_ms", p->time_boot_ms}, {"x", p->x}, {"y", p->y}, {"z", p->z}, {"vx", p->vx}, {"vy", p->vy}, {"vz", p->vz}};
  } else if (const auto* a = std::get_if<ml::Attitude>(&m)) {
    j["name"] = "ATTITUDE";
    j["fields"] = {{"time_boot_ms", a->time_boot_ms}, {"roll", a->roll}, {"pitch", a->pitch}, {"yaw", a->yaw}};
  } else if (const auto* d = std::get_if<ml::DistanceSensor>(&m)) {
    j["name"] = "DISTANCE_SENSOR";
    j["fields"] = {{"time_boot_ms", d->time_boot_ms}, {"current_distance", d->current_distance}, {"min_distance", d->min_distance},
                   {"max_distance", d->max_distance}, {"orientation", d->orientation}};
  }
  return j.dump();
}

/// The same flight as a .tlog written by node-mavlink, with SYS_STATUS records among them.
std::string writeNodeTlog(const std::string& dir) {
  std::string script = "[";
  int index = 0;
  for (const auto& [t, m] : flight()) {
    script += (index ? "," : "") + messageJson(t, m);
    if (++index % 10 == 0)
      script += ",{\"t_us\":\"" + std::to_string(stampUs(t)) + "\",\"name\":\"SYS_STATUS\",\"fields\":{\"voltage_battery\":12000}}";
  }
  script += "]";
  std::ofstream(dir + "/script.json") << script;
  const std::string path = dir + "/node.tlog";
  const std::string command = "node '" + (ml::testing::nodePeerDir() / "tlog.js").string() + "' '" + dir + "/script.json' '" + path + "' > /dev/null";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  return path;
}

/// An MJPEG video from OpenCV's own writer: `frames` frames at `fps`.
std::string writeVideo(const std::string& dir, int frames, double fps) {
  const std::string path = dir + "/camera.avi";
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(64, 48));
  EXPECT_TRUE(writer.isOpened());
  for (int i = 0; i < frames; ++i) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(i % 256, 80, 160)));
  return path;
}

struct Tool {
  int code = -1;
  std::string output;
};
Tool runTool(const std::string& args) {
  const std::string command = std::string(SAFELAND_TLOG_TOOL) + " " + args + " 2>&1";
  Tool t;
  FILE* pipe = ::popen(command.c_str(), "r");
  char buffer[4096];
  std::size_t n;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) t.output.append(buffer, n);
  const int status = ::pclose(pipe);
  t.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return t;
}

using Row = std::map<std::string, std::string>;
std::vector<Row> readCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream h(line);
  for (std::string cell; std::getline(h, cell, ',');) header.push_back(cell);
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream c(line);
    for (std::string cell; std::getline(c, cell, ',');) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    EXPECT_EQ(cells.size(), header.size()) << line;
    Row r;
    for (std::size_t i = 0; i < header.size() && i < cells.size(); ++i) r[header[i]] = cells[i];
    rows.push_back(r);
  }
  return rows;
}

/// Every row against the script: T = offset + the frame's video time. Rows inside the flight get
/// its values (floats of the log: 1e-4 m; the range is in whole cm but linear, so interpolation
/// between exact samples is exact to the CSV's 4 decimals); rows more than max_age past its end get
/// no vehicle state.
void expectRowsMatchTheFlight(const std::vector<Row>& rows, double offset_s, double fps, std::size_t frames) {
  ASSERT_EQ(rows.size(), frames);
  const double end_s = (kSamples - 1) / kRateHz;
  int inside = 0, after = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Row& r = rows[k];
    const double video_s = k / fps;
    const double t = offset_s + video_s;
    EXPECT_NEAR(std::stod(r.at("time_s")), video_s, 1e-6) << "frame " << k;
    EXPECT_NEAR(std::stod(r.at("log_time_s")), kLogStartUnixS + t, 1e-5) << "frame " << k;
    if (t <= end_s) {
      ++inside;
      ASSERT_FALSE(r.at("altitude_m").empty()) << "frame " << k << ": " << r.at("missing");
      EXPECT_NEAR(std::stod(r.at("altitude_m")), rangeM(t), 1e-4) << "frame " << k;
      EXPECT_NEAR(std::stod(r.at("height_m")), rangeM(t), 1e-4) << "frame " << k;
      EXPECT_NEAR(std::stod(r.at("x_m")), northM(t), 1e-4) << "frame " << k;
      EXPECT_NEAR(std::stod(r.at("y_m")), eastM(t), 1e-4) << "frame " << k;
      EXPECT_NEAR(ml::wrapAngle(std::stod(r.at("yaw_rad")) - (yawNedRad(t) + kPi / 2)), 0.0, 1e-5) << "frame " << k;
      EXPECT_NEAR(std::stod(r.at("vx_mps")), 0.5, 1e-6);
      EXPECT_NEAR(std::stod(r.at("vy_mps")), 0.25, 1e-6);
      EXPECT_NEAR(std::stod(r.at("vz_mps")), -1.0, 1e-6);  // NED down 1 m/s = sinking
      EXPECT_TRUE(r.at("missing").empty()) << r.at("missing");
    } else if (t > end_s + 0.5 + 0.01) {  // beyond max_age_s (0.5 s) of the last sample
      ++after;
      EXPECT_TRUE(r.at("altitude_m").empty()) << "frame " << k;
      EXPECT_TRUE(r.at("x_m").empty()) << "frame " << k;
      EXPECT_THAT(r.at("missing"), HasSubstr("no fresh LOCAL_POSITION_NED"));
    }
  }
  EXPECT_GT(inside, 0);
  if (offset_s + (frames - 1) / fps > end_s + 0.6) {
    EXPECT_GT(after, 0);
  }
}

TEST(TlogReader, ReadsRecordsSkipsUnknownIdsAndResynchronisesAfterGarbage) {
  const std::string dir = tempDir("reader");
  safeland::tlog::ReadStats stats;
  const auto records = safeland::tlog::readTlog(writeOwnTlog(dir), stats);
  const std::size_t messages = flight().size();
  EXPECT_EQ(records.size(), messages);
  EXPECT_EQ(stats.messages, messages);
  EXPECT_EQ(stats.unknown_msgid, messages / 10);
  EXPECT_GE(stats.resyncs, 1u);  // the garbage (and the broken record)
  EXPECT_GE(stats.bytes_skipped, 37u);
  EXPECT_DOUBLE_EQ(stats.first_t_s, kLogStartUnixS);
  EXPECT_NEAR(stats.last_t_s, kLogStartUnixS + 5.0, 0.0011);  // the last ATTITUDE or the SYS_STATUS after it
  const auto in = safeland::tlog::telemetryInput(records, -1);
  EXPECT_EQ(in.position.size(), static_cast<std::size_t>(kSamples));
  EXPECT_EQ(in.distance.size(), static_cast<std::size_t>(kSamples));
  EXPECT_TRUE(safeland::tlog::telemetryInput(records, 7).position.empty());  // another system id
  fs::remove_all(dir);

  std::vector<std::uint8_t> noise(500, 0x55);
  EXPECT_THROW(safeland::tlog::parseTlog(noise, "noise.tlog", stats), std::runtime_error);
  try {
    safeland::tlog::parseTlog({}, "empty.tlog", stats);
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("empty.tlog: empty file"));
  }
}

// A log of an autopilot that signs (PX4 1.17+ with a key signs every frame): read without the key
// (signatures unchecked, counted), and with it only frames signed with that key and newer than
// their stream's last; altered, other-key, replayed and unsigned frames are skipped and counted.
TEST(TlogReader, SignedLogReadWithoutAKeyAndCheckedWithOne) {
  const ml::SigningKey key = ml::signingKeyFromPassphrase("safeland");
  ml::Signer signer(ml::SigningOptions{key, 3, false});
  std::vector<std::uint8_t> bytes;
  std::uint8_t seq = 0;
  std::size_t signed_count = 0;
  std::vector<std::uint8_t> first_signed;
  for (const auto& [t, message] : flight()) {
    const auto frame = signer.encode(message, seq++, 1, 1, std::chrono::system_clock::time_point(std::chrono::microseconds(stampUs(t))));
    if (first_signed.empty()) first_signed = frame;
    appendRecord(bytes, stampUs(t), frame);
    ++signed_count;
  }
  const std::size_t good = signed_count;
  // Four frames it must refuse with the key: the first frame again (a replay), one whose signature
  // was altered, one signed with another key, and one unsigned.
  appendRecord(bytes, stampUs(5.01), first_signed);
  ml::Attitude forged;
  forged.yaw = 3.0f;
  auto altered = signer.encode(forged, seq++, 1, 1, std::chrono::system_clock::time_point(std::chrono::microseconds(stampUs(5.02))));
  altered.back() ^= 0x01;  // the signature follows the checksum: the frame still checks, its signature not
  appendRecord(bytes, stampUs(5.02), altered);
  ml::Signer other(ml::SigningOptions{ml::signingKeyFromPassphrase("another"), 3, false});
  appendRecord(bytes, stampUs(5.03), other.encode(forged, seq++, 1, 1));
  appendRecord(bytes, stampUs(5.04), ml::encode(forged, seq++, 1, 1));

  safeland::tlog::ReadStats stats;
  const auto unchecked = safeland::tlog::parseTlog(bytes, "signed.tlog", stats);
  EXPECT_EQ(unchecked.size(), good + 4) << "without a key every frame is read";
  EXPECT_EQ(stats.signed_frames, good + 3);
  EXPECT_EQ(stats.signed_verified, 0u);

  safeland::tlog::SigningCheck check;
  check.key = key;
  const auto verified = safeland::tlog::parseTlog(bytes, "signed.tlog", stats, check);
  EXPECT_EQ(verified.size(), good);
  EXPECT_EQ(stats.signed_verified, good);
  EXPECT_EQ(stats.signature_replayed, 1u);
  EXPECT_EQ(stats.bad_signature, 2u);
  EXPECT_EQ(stats.unsigned_dropped, 1u);
  for (const auto& r : verified) {
    if (const auto* a = std::get_if<ml::Attitude>(&r.received.message)) {
      EXPECT_NE(a->yaw, 3.0f) << "a forged attitude was read";
    }
  }
  EXPECT_EQ(safeland::tlog::telemetryInput(verified, -1).position.size(), static_cast<std::size_t>(kSamples));
  check.accept_unsigned = true;
  EXPECT_EQ(safeland::tlog::parseTlog(bytes, "signed.tlog", stats, check).size(), good + 1);

  check.key = ml::signingKeyFromPassphrase("wrong");
  check.accept_unsigned = false;
  try {
    safeland::tlog::parseTlog(bytes, "signed.tlog", stats, check);
    ADD_FAILURE() << "a log read with the wrong key";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("signed.tlog: no record passes the signing key"));
    EXPECT_THAT(e.what(), HasSubstr(std::to_string(good + 3) + " signed with another key"));  // the replayed copy too
  }
}

TEST(TlogToCsv, OwnEncoderVideoWithGivenOffset) {
  const std::string dir = tempDir("own");
  const std::string tlog = writeOwnTlog(dir);
  const std::string video = writeVideo(dir, 90, 30.0);  // 3 s
  const Tool t = runTool("--tlog " + tlog + " --video " + video + " --offset-s 1.5 --out " + dir + "/telemetry.csv");
  ASSERT_EQ(t.code, 0) << t.output;
  EXPECT_THAT(t.output, HasSubstr("90 frames, 90 with a vehicle state"));
  EXPECT_THAT(t.output, HasSubstr("damaged place"));  // the garbage is reported
  expectRowsMatchTheFlight(readCsv(dir + "/telemetry.csv"), 1.5, 30.0, 90);
  std::ifstream report_file(dir + "/telemetry.csv.json");
  const json report = json::parse(report_file);
  EXPECT_EQ(report.at("offset_method"), "--offset-s");
  EXPECT_NEAR(report.at("video_start_minus_log_start_s").get<double>(), 1.5, 1e-6);
  EXPECT_EQ(report.at("log").at("unknown_msgid").get<int>(), static_cast<int>(flight().size() / 10));

  // The replay source reads the CSV (rows by order for a video) and its frames carry the state.
  auto source = safeland::testing::StageHarness::create<safeland::SourceStage>(
      "safeland.source.replay", {{"input", video}, {"telemetry_csv", dir + "/telemetry.csv"}, {"fx_px", 100.0}});
  safeland::Frame frame;
  safeland::GroundTruth truth;
  for (int k = 0; k < 90; ++k) {
    ASSERT_TRUE(source->read(frame, truth).isOk()) << k;
    const double time = 1.5 + k / 30.0;
    ASSERT_TRUE(frame.vehicle.valid) << k;
    EXPECT_NEAR(frame.vehicle.position_m.x, northM(time), 1e-4);
    EXPECT_NEAR(*frame.rangefinder_altitude_m, rangeM(time), 1e-4);
    EXPECT_NEAR(frame.time_s, k / 30.0, 1e-6);
  }
  source.reset();
  fs::remove_all(dir);
}

TEST(TlogToCsv, NodeMavlinkTlogAndAFrameFolderPastTheEndOfTheFlight) {
  if (const std::string why = ml::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("node");
  const std::string tlog = writeNodeTlog(dir);
  fs::create_directories(dir + "/frames");
  for (int k = 0; k < 30; ++k) cv::imwrite(cv::format("%s/frames/f%03d.png", dir.c_str(), k), cv::Mat(24, 32, CV_8UC3, cv::Scalar(k, 0, 0)));
  // Frames at 10 Hz from 3.5 s: the last ones lie past the flight's end (5 s) and get no state.
  const Tool t = runTool("--tlog " + tlog + " --frames " + dir + "/frames --fps 10 --offset-s 3.5 --out " + dir + "/telemetry.csv");
  ASSERT_EQ(t.code, 0) << t.output;
  EXPECT_THAT(t.output, ::testing::Not(HasSubstr("damaged place")));  // node's log is clean
  const auto rows = readCsv(dir + "/telemetry.csv");
  expectRowsMatchTheFlight(rows, 3.5, 10.0, 30);
  EXPECT_EQ(rows.front().at("file"), "f000.png");
  EXPECT_EQ(rows.back().at("file"), "f029.png");
  fs::remove_all(dir);
}

TEST(TlogToCsv, OffsetFromTheVideosCreationTime) {
  if (ml::testing::findInPath("ffmpeg").empty() || ml::testing::findInPath("ffprobe").empty())
    GTEST_SKIP() << "ffmpeg/ffprobe not found (Debian package ffmpeg, installed by scripts/setup.sh)";
  const std::string dir = tempDir("creation");
  const std::string tlog = writeOwnTlog(dir);
  // Recorded from 1 s after the log's start, as its metadata says (whole seconds, as MP4 stores them).
  const std::string video = dir + "/camera.mp4";
  const std::string command = "ffmpeg -v error -y -f lavfi -i testsrc=size=64x48:rate=10 -t 2 -c:v mpeg4 "
                              "-metadata creation_time=2025-12-17T19:33:21Z '" + video + "'";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const Tool t = runTool("--tlog " + tlog + " --video " + video + " --offset-from creation_time --out " + dir + "/telemetry.csv");
  ASSERT_EQ(t.code, 0) << t.output;
  std::ifstream report_file(dir + "/telemetry.csv.json");
  const json report = json::parse(report_file);
  EXPECT_EQ(report.at("offset_method"), "creation_time");
  EXPECT_NEAR(report.at("video_start_minus_log_start_s").get<double>(), 1.0, 1e-6);
  expectRowsMatchTheFlight(readCsv(dir + "/telemetry.csv"), 1.0, 10.0, 20);
  fs::remove_all(dir);
}

TEST(TlogToCsv, BadInputIsNamed) {
  const std::string dir = tempDir("bad");
  const std::string tlog = writeOwnTlog(dir);
  const std::string video = writeVideo(dir, 10, 30.0);
  Tool t = runTool("--tlog " + tlog + " --video " + video + " --out " + dir + "/t.csv");
  EXPECT_EQ(t.code, 2);
  EXPECT_THAT(t.output, HasSubstr("--offset-s"));
  t = runTool("--tlog " + dir + "/missing.tlog --video " + video + " --offset-s 0 --out " + dir + "/t.csv");
  EXPECT_EQ(t.code, 2);
  EXPECT_THAT(t.output, HasSubstr("missing.tlog: cannot open"));
  std::ofstream(dir + "/noise.tlog") << std::string(300, 'x');
  t = runTool("--tlog " + dir + "/noise.tlog --video " + video + " --offset-s 0 --out " + dir + "/t.csv");
  EXPECT_EQ(t.code, 2);
  EXPECT_THAT(t.output, HasSubstr("noise.tlog: no MAVLink record found"));
  t = runTool("--tlog " + tlog + " --video " + video + " --offset-s 3600 --out " + dir + "/t.csv");
  EXPECT_EQ(t.code, 1);
  EXPECT_THAT(t.output, HasSubstr("do not overlap"));
  t = runTool("--tlog " + tlog + " --frames " + dir + " --offset-s 0 --out " + dir + "/t.csv");
  EXPECT_EQ(t.code, 2);
  EXPECT_THAT(t.output, HasSubstr("--fps"));
  EXPECT_FALSE(fs::exists(dir + "/t.csv"));
  fs::remove_all(dir);
}

}  // namespace
