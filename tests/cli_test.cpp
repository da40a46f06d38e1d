// The `safeland` command end to end: exit codes, messages on stderr, outputs on disk.
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <safeland/framework/pipeline.hpp>
#include <unistd.h>

using ::testing::HasSubstr;
namespace fs = std::filesystem;

namespace {

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

Result runCli(const std::string& args) {
  const std::string command = std::string(SAFELAND_CLI) + " " + args + " --plugin-path " + SAFELAND_TEST_PLUGIN_DIR + " 2>&1";
  Result result;
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buffer;
  while (std::fgets(buffer.data(), buffer.size(), pipe)) result.output += buffer.data();
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

/// A 60x40 image with texture (a constant one is an input fault).
cv::Mat texturedImage() {
  cv::Mat image(40, 60, CV_8UC3);
  cv::RNG(5).fill(image, cv::RNG::UNIFORM, 40, 200);
  return image;
}

std::string writeFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

const char* kGood = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 4}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
  log:
    plugin: safeland.sink.jsonl
)";

}  // namespace

TEST(Cli, VersionPrintsVersionAndAbi) {
  const Result r = runCli("version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("safeland 0.8.1 (plugin ABI 7)"));
}

TEST(Cli, ValidateBrokenFilePrintsEveryProblemAndExits2) {
  const std::string path = writeFile("broken.yaml", R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: -1, framez: 3}
  zones:
    plugin: safeland.detector.test_constnt
    inputs: {frame: camera.frame}
)");
  const Result r = runCli("validate " + path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr(path + ":5:14: stage 'camera': parameter 'frames'"));
  EXPECT_THAT(r.output, HasSubstr(path + ":5:26: stage 'camera': unknown parameter 'framez'"));
  EXPECT_THAT(r.output, HasSubstr(path + ":7:13: stage 'zones': unknown plugin 'safeland.detector.test_constnt' (did you mean 'safeland.detector.test_constant'?)"));
  EXPECT_THAT(r.output, HasSubstr("3 errors"));
}

TEST(Cli, ValidateGoodFileExits0) {
  const Result r = runCli("validate " + writeFile("good.yaml", kGood));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST(Cli, MissingPipelineFileExits2) {
  const Result r = runCli("validate /nonexistent/pipeline.yaml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("/nonexistent/pipeline.yaml: cannot open pipeline file"));
}

TEST(Cli, RunWritesFramesAndSummary) {
  const std::string out = ::testing::TempDir() + "/cli_run_out";
  fs::remove_all(out);
  const Result r = runCli("run " + writeFile("run.yaml", kGood) + " --out " + out + " --max-frames 3 --set camera.frames=10");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream frames(out + "/frames.jsonl");
  int lines = 0;
  for (std::string line; std::getline(frames, line); ++lines)
    EXPECT_EQ(nlohmann::json::parse(line)["streams"]["zones.zones"]["value"].size(), 1u);
  EXPECT_EQ(lines, 3);
  std::ifstream summary(out + "/summary.json");
  EXPECT_EQ(nlohmann::json::parse(summary)["frames"], 3);
}

// --threads: the run says how many threads it used and summary.json records it; 0 is refused (exit 2)
// naming the option, before anything runs.
TEST(Cli, RunThreadsOption) {
  const std::string yaml = writeFile("threads.yaml", std::string(kGood) + R"(  movers:
    plugin: safeland.tracker.test_empty
    inputs: {frame: camera.frame}
)");
  const std::string out = ::testing::TempDir() + "/cli_threads";
  fs::remove_all(out);
  const Result r = runCli("run " + yaml + " --out " + out + " --threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("4 frames in"));
  EXPECT_THAT(r.output, HasSubstr("on 2 threads"));
  std::ifstream summary(out + "/summary.json");
  EXPECT_EQ(nlohmann::json::parse(summary)["threads"], 2);
  const Result zero = runCli("run " + yaml + " --out " + out + " --threads 0");
  EXPECT_EQ(zero.exit_code, 2) << zero.output;
  EXPECT_THAT(zero.output, HasSubstr("--threads"));
}

// --watchdog on (the default) and off both run; another value, or a bad deadline_ms: in the file, is
// refused with exit 2 naming the option or the file, line and stage.
TEST(Cli, RunWatchdogOption) {
  std::string text = kGood;
  text.replace(text.find("    inputs: {frame: camera.frame}"), 0, "    deadline_ms: 5000\n");
  const std::string yaml = writeFile("watchdog.yaml", text);
  const std::string out = ::testing::TempDir() + "/cli_watchdog";
  for (const char* mode : {"", " --watchdog on", " --watchdog off"}) {
    fs::remove_all(out);
    const Result r = runCli("run " + yaml + " --out " + out + mode);
    ASSERT_EQ(r.exit_code, 0) << mode << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr("4 frames in"));
  }
  const Result bad = runCli("run " + yaml + " --out " + out + " --watchdog maybe");
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_THAT(bad.output, HasSubstr("--watchdog: maybe not in {on,off}"));
  text.replace(text.find("deadline_ms: 5000"), 17, "deadline_ms: soon");
  const Result soon = runCli("validate " + writeFile("watchdog_bad.yaml", text));
  EXPECT_EQ(soon.exit_code, 2) << soon.output;
  EXPECT_THAT(soon.output, HasSubstr("watchdog_bad.yaml:8:18: stage 'zones': deadline_ms must be a time in milliseconds"));
}

TEST(Cli, BadOverrideExits2) {
  const Result r = runCli("run " + writeFile("override.yaml", kGood) + " --set camera.frames=lots");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--set camera.frames=lots"));
}

TEST(Cli, PluginsJsonListsKindsPortsAndParameters) {
  const Result r = runCli("plugins --json");
  ASSERT_EQ(r.exit_code, 0);
  const auto start = r.output.find('[');
  ASSERT_NE(start, std::string::npos);
  const auto plugins = nlohmann::json::parse(r.output.substr(start));
  bool found = false;
  for (const auto& p : plugins)
    if (p["type_id"] == "safeland.detector.test_constant") {
      found = true;
      EXPECT_EQ(p["kind"], "detector");
      EXPECT_EQ(p["inputs"][0]["name"], "frame");
      EXPECT_EQ(p["outputs"][0]["type"], "zones");
      EXPECT_EQ(p["params"][3]["choices"], nlohmann::json::array({"fast", "exact"}));
    }
  EXPECT_TRUE(found);
}

TEST(Cli, DetectRefusesABlackImageAsAnInputFault) {
  const std::string image = ::testing::TempDir() + "/detect_black.png";
  ASSERT_TRUE(cv::imwrite(image, cv::Mat(40, 60, CV_8UC3, cv::Scalar::all(0))));
  const std::string yaml = writeFile("detect_black.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter}
  a: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
)");
  const Result r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --json");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("image black (100.0 % of pixels at 5 or less)"));
  EXPECT_EQ(r.output.find("\"detector\""), std::string::npos) << "a zone was reported on a black image";
}

// A JPEG with a marker planted in its entropy-coded data (its end-of-image marker intact):
// cv::imread decoded it with a warning only; detect refuses it with libjpeg's reason.
TEST(Cli, DetectRefusesADamagedJpegNamingTheFile) {
  const std::string image = ::testing::TempDir() + "/detect_damaged.jpg";
  std::vector<std::uint8_t> jpeg;
  cv::Mat textured(240, 320, CV_8UC3);
  cv::RNG(5).fill(textured, cv::RNG::UNIFORM, 0, 256);
  ASSERT_TRUE(cv::imencode(".jpg", textured, jpeg));
  jpeg[jpeg.size() / 2] = 0xFF;
  jpeg[jpeg.size() / 2 + 1] = 0xD5;
  std::ofstream(image, std::ios::binary).write(reinterpret_cast<const char*>(jpeg.data()), static_cast<std::streamsize>(jpeg.size()));
  const std::string yaml = writeFile("detect_damaged.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter}
  a: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
)");
  const Result r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --json");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(image + ": damaged JPEG (libjpeg: Corrupt JPEG data"));
  EXPECT_EQ(r.output.find("\"detector\""), std::string::npos) << "a zone was reported on a damaged image";
}

TEST(Cli, DetectRunsOnlyTheDetectorsOnOneImageAndPrintsJson) {
  const std::string image = ::testing::TempDir() + "/detect_input.png";
  ASSERT_TRUE(cv::imwrite(image, texturedImage()));
  // fail_at: 0 would make the source fail on its first frame: detect must not read frames at all.
  const std::string yaml = writeFile("detect.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {fail_at: 0}}
  a: {plugin: safeland.detector.test_constant, params: {radius_px: 3}, inputs: {frame: camera.frame}}
  b: {plugin: safeland.detector.test_constant, params: {radius_px: 5}, inputs: {frame: camera.frame}}
)");
  const Result r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto zones = nlohmann::json::parse(r.output.substr(r.output.find('[')));
  ASSERT_EQ(zones.size(), 2u);
  EXPECT_EQ(zones[0]["detector"], "a");
  EXPECT_DOUBLE_EQ(zones[0]["diameter_m"].get<double>(), 2 * 3 * 20 / 100.0);  // D = d_px * H / f
  EXPECT_EQ(zones[1]["detector"], "b");
  EXPECT_DOUBLE_EQ(zones[1]["radius_px"].get<double>(), 5.0);
}

// --labels and --classes: what lies under each zone. The test detectors put their zones at the
// image's corner (0, 0): radius 2 px covers only the road strip (x <= 2), radius 5 px mostly road
// but also lawn and a person's pixel at (4, 0).
TEST(Cli, DetectWithLabelsSaysWhatLiesUnderEachZone) {
  const std::string image = ::testing::TempDir() + "/detect_labels_input.png";
  ASSERT_TRUE(cv::imwrite(image, texturedImage()));
  cv::Mat labels(40, 60, CV_8UC1, cv::Scalar(2));  // lawn
  labels.colRange(0, 3).setTo(1);                  // road strip
  labels.at<std::uint8_t>(0, 4) = 5;               // a person
  labels.at<std::uint8_t>(1, 4) = 3;               // lawn of the second shade (the table names both "lawn")
  const std::string label_path = ::testing::TempDir() + "/detect_labels_gt.png";
  ASSERT_TRUE(cv::imwrite(label_path, labels));
  const std::string classes = writeFile("detect_labels_classes.yaml", "encoding: id\nclasses:\n"
                                                                         "  - {value: 1, name: road, role: road}\n"
                                                                         "  - {value: 2, name: lawn, role: landable}\n"
                                                                         "  - {value: 3, name: lawn, role: landable}\n"
                                                                         "  - {value: 5, name: person, role: moving}\n");
  const std::string yaml = writeFile("detect_labels.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {fail_at: 0}}
  narrow: {plugin: safeland.detector.test_constant, params: {radius_px: 2}, inputs: {frame: camera.frame}}
  wide: {plugin: safeland.detector.test_constant, params: {radius_px: 5}, inputs: {frame: camera.frame}}
)");
  const std::string args = "detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --labels " + label_path;
  Result r = runCli(args + " --classes " + classes + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto zones = nlohmann::json::parse(r.output.substr(r.output.find('[')));
  ASSERT_EQ(zones.size(), 2u);
  EXPECT_EQ(zones[0]["under"], nlohmann::json({{"road", 1.0}})) << zones[0].dump();
  EXPECT_FALSE(zones[0]["unsafe"].get<bool>());
  EXPECT_TRUE(zones[0]["on_road"].get<bool>());
  const auto& wide = zones[1]["under"];
  ASSERT_EQ(wide.size(), 3u) << "one share per class name: " << wide.dump();
  ASSERT_TRUE(wide.contains("person") && wide.contains("lawn") && wide.contains("road")) << wide.dump();
  EXPECT_NEAR(wide["person"].get<double>() + wide["lawn"].get<double>() + wide["road"].get<double>(), 1.0, 1e-12);
  EXPECT_GT(wide["road"].get<double>(), 0.5) << "the strip x <= 2 holds most of the quarter disc";
  EXPECT_TRUE(zones[1]["on_road"].get<bool>());
  EXPECT_TRUE(zones[1]["unsafe"].get<bool>()) << "a zone touching a person is unsafe, however little of it";
  // Text: a line per zone and the summary.
  r = runCli(args + " --classes " + classes);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("under: road 100.0 %  on road"));
  EXPECT_THAT(r.output, HasSubstr("labels: 2 zones, 1 unsafe"));
  // Errors name what is missing or wrong.
  r = runCli(args);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--labels needs --classes FILE"));
  r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --classes " + classes);
  EXPECT_EQ(r.exit_code, 2) << "a class table without labels is a mistake, not ignored";
  EXPECT_THAT(r.output, HasSubstr("--labels"));
  const std::string small = ::testing::TempDir() + "/detect_labels_small.png";
  ASSERT_TRUE(cv::imwrite(small, labels(cv::Rect(0, 0, 30, 20))));
  r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --labels " + small + " --classes " + classes);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr(small + ": labels are 30x20 but the image is 60x40"));
  // A device as the class table is refused before reading (yaml-cpp's LoadFile read /dev/zero for ever).
  r = runCli(args + " --classes /dev/zero");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("class table /dev/zero: not a regular file (a character device); refused before reading"));
}

TEST(Cli, DetectRunsFrameAndZoneFiltersAndListsOnlyTheFinalZones) {
  const std::string image = ::testing::TempDir() + "/detect_filter_input.png";
  ASSERT_TRUE(cv::imwrite(image, texturedImage()));
  const std::string yaml = writeFile("detect_filters.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {fail_at: 0}}
  dim: {plugin: safeland.filter.test_halve, inputs: {frame: camera.frame}}
  narrow: {plugin: safeland.detector.test_constant, params: {radius_px: 2}, inputs: {frame: dim.frame}}
  wide: {plugin: safeland.detector.test_constant, params: {radius_px: 5}, inputs: {frame: dim.frame}}
  veto: {plugin: safeland.filter.test_min_radius, params: {min_radius_px: 3}, inputs: {frame: dim.frame, zones: narrow.zones}}
)");
  // JSON: the filter's kept zones (none) replace narrow's; wide is not filtered.
  Result r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto zones = nlohmann::json::parse(r.output.substr(r.output.find('[')));
  ASSERT_EQ(zones.size(), 1u) << r.output;
  EXPECT_EQ(zones[0]["detector"], "wide");
  // Text: the vetoed zone is listed with its reason.
  r = runCli("detect " + yaml + " --image " + image + " --altitude-m 20 --fx-px 100");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("veto         vetoed"));
  EXPECT_THAT(r.output, HasSubstr("(narrower than min_radius_px)"));
}

// A pair: the previous photo goes through the frame filters first, from where it was taken. The test
// filter writes that pose back as depth, so the offsets, the height and the yaw are checked exactly.
TEST(Cli, DetectWithAPreviousPhotoGivesTheFrameFiltersThePair) {
  const std::string image = ::testing::TempDir() + "/pair_now.png", before = ::testing::TempDir() + "/pair_before.png";
  ASSERT_TRUE(cv::imwrite(image, texturedImage()));
  ASSERT_TRUE(cv::imwrite(before, texturedImage()));
  const std::string yaml = writeFile("detect_pair.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {fail_at: 0}}
  pair: {plugin: safeland.filter.test_pair, inputs: {frame: camera.frame}}
  a: {plugin: safeland.detector.test_constant, inputs: {frame: pair.frame}}
)");
  const std::string depth = ::testing::TempDir() + "/pair_depth.tiff";
  const auto pose = [&](const std::string& args) {
    fs::remove(depth);
    const Result r = runCli("detect " + yaml + " --image " + image + " --previous " + before + " --altitude-m 20 --fx-px 100 --depth-out " +
                            depth + " " + args);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    const cv::Mat d = cv::imread(depth, cv::IMREAD_UNCHANGED);
    EXPECT_EQ(d.type(), CV_32FC1) << r.output;
    if (d.type() != CV_32FC1) return cv::Vec4f();
    return cv::Vec4f(d.at<float>(0, 0), d.at<float>(0, 1), d.at<float>(0, 2), d.at<float>(0, 3)) - cv::Vec4f::all(1000.0f);
  };
  const cv::Vec4f given = pose("--previous-offset-m 3,-4 --previous-altitude-m 25 --previous-yaw-deg 10");
  EXPECT_NEAR(given[0], 3.0f, 1e-4);
  EXPECT_NEAR(given[1], -4.0f, 1e-4);
  EXPECT_NEAR(given[2], 5.0f, 1e-4);
  EXPECT_NEAR(given[3], 10.0f, 1e-4);
  // From GPS: the previous photo 30 m north of this one, 2 m higher; this camera's top edge faces
  // east (yaw 90), so north is to the image's left: x = -30 m, y = 0. Yaw 90 -> 100: +10 degrees.
  const double north_deg = 30.0 / 6371008.8 * 180.0 / M_PI;
  const std::string csv = writeFile("pair_exif.csv", fmt::format("file,lat,lon,exif_gps_altitude_m,dji_camera_yaw_deg\n"
                                                                 "pair_now.png,41.5,-83.7,120,90\npair_before.png,{:.9f},-83.7,122,100\n",
                                                                 41.5 + north_deg));
  const cv::Vec4f gps = pose("--exif-csv " + csv);
  EXPECT_NEAR(gps[0], -30.0f, 0.01);
  EXPECT_NEAR(gps[1], 0.0f, 0.01);
  EXPECT_NEAR(gps[2], 2.0f, 1e-4);
  EXPECT_NEAR(gps[3], 10.0f, 1e-4);
  // A PNG holds at most 65.535 m in millimetres: said, not clipped.
  const Result r = runCli("detect " + yaml + " --image " + image + " --previous " + before + " --altitude-m 80 --fx-px 100 "
                          "--previous-offset-m 1,0 --depth-out " + ::testing::TempDir() + "/pair_depth.png");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("does not fit a 16-bit PNG"));
  // A device as the EXIF CSV is refused before reading (getline read /dev/zero until memory ran out).
  const Result device = runCli("detect " + yaml + " --image " + image + " --previous " + before +
                               " --altitude-m 20 --fx-px 100 --exif-csv /dev/zero");
  EXPECT_EQ(device.exit_code, 2) << device.output;
  EXPECT_THAT(device.output, HasSubstr("--exif-csv /dev/zero: not a regular file (a character device); refused before reading"));
  // Without a pose for the previous photo: a clear error.
  EXPECT_THAT(runCli("detect " + yaml + " --image " + image + " --previous " + before + " --altitude-m 20 --fx-px 100").output,
              HasSubstr("--previous needs --previous-offset-m X,Y or --exif-csv FILE"));
}

// A live source that stops delivering: `run --not-ready-limit-s` bounds the wait, exit 1 naming why.
TEST(Cli, RunEndsWhenTheSourceGivesNoFrameForTheNotReadyLimit) {
  const std::string yaml = writeFile("not_ready.yaml", R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {frames: 10, not_ready_from: 2}}
  zones: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
  log: {plugin: safeland.sink.jsonl}
)");
  const std::string out = ::testing::TempDir() + "/cli_not_ready";
  const Result r = runCli("run " + yaml + " --out " + out + " -q --not-ready-limit-s 0.3");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("the source has given no frame for"));
  EXPECT_TRUE(fs::exists(out + "/summary.json"));
  EXPECT_EQ(runCli("run " + yaml + " --not-ready-limit-s 0").exit_code, 2) << "a zero limit is refused";
}

// Limits instead of hangs (issue 16): a pipeline "file" that is a device or huge is refused before
// a byte is read (/dev/zero used to be read to 2 GB, /dev/urandom never returned).
TEST(Cli, PipelineThatIsADeviceAFifoOrHugeIsRefusedBeforeReading) {
  for (const char* device : {"/dev/zero", "/dev/urandom"}) {
    const Result r = runCli(std::string("validate ") + device);
    EXPECT_EQ(r.exit_code, 2) << device << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(std::string(device) + ": cannot open pipeline file: not a regular file (a character device); refused before reading"));
  }
  const std::string fifo = ::testing::TempDir() + "/pipeline_fifo.yaml";
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  Result r = runCli("validate " + fifo);  // would block in open() for ever if it were opened
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("not a regular file (a FIFO)"));
  fs::remove(fifo);
  // A sparse file just over the 4 MiB limit: its size is read, not its content.
  const std::string huge = ::testing::TempDir() + "/huge_pipeline.yaml";
  { std::ofstream(huge) << "schema_version: 1\n"; }
  fs::resize_file(huge, (4u << 20) + 1);
  r = runCli("validate " + huge);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(fmt::format("{}: cannot open pipeline file: {} bytes, more than the limit of {} bytes", huge,
                                              (4u << 20) + 1, 4u << 20)));
  fs::remove(huge);
}

// Ctrl-C (and SIGTERM, SIGHUP, SIGQUIT) while a pipeline loads ends safeland at once with exit
// 128 + signal: nothing has been written yet. The test stage spends 30 s in configure and marks
// when it has started, so the signal surely arrives during the load.
TEST(Cli, SignalWhileLoadingEndsAtOnce) {
  for (int sig : {SIGINT, SIGTERM}) {
    const std::string started = ::testing::TempDir() + "/configure_started_" + std::to_string(sig);
    fs::remove(started);
    const std::string pipeline = writeFile("slow_load.yaml", fmt::format(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {{frames: 3, configure_s: 30, configure_started_file: {}}}
)", started));
    for (const char* command : {"validate", "run"}) {
      fs::remove(started);
      const std::string err_file = ::testing::TempDir() + "/slow_load_stderr.txt";
      const pid_t pid = ::fork();
      ASSERT_GE(pid, 0);
      if (pid == 0) {
        std::freopen(err_file.c_str(), "w", stderr);
        const std::string out = ::testing::TempDir() + "/slow_load_out";
        ::execl(SAFELAND_CLI, SAFELAND_CLI, command, pipeline.c_str(), "--plugin-path", SAFELAND_TEST_PLUGIN_DIR,
                std::string(command) == "run" ? "--out" : nullptr, out.c_str(), nullptr);
        ::_exit(127);
      }
      const auto start = std::chrono::steady_clock::now();
      while (!fs::exists(started) && std::chrono::steady_clock::now() - start < std::chrono::seconds(20))
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      ASSERT_TRUE(fs::exists(started)) << "the load never started";
      ::kill(pid, sig);
      int status = 0;
      ASSERT_EQ(::waitpid(pid, &status, 0), pid);
      const auto waited = std::chrono::steady_clock::now() - start;
      EXPECT_LT(waited, std::chrono::seconds(25)) << "the load ran to its end: the signal did not stop it";
      ASSERT_TRUE(WIFEXITED(status)) << command << ": killed by the signal instead of exiting";
      EXPECT_EQ(WEXITSTATUS(status), 128 + sig) << command;
      std::ifstream err(err_file);
      const std::string text((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
      EXPECT_THAT(text, HasSubstr("interrupted while loading; nothing was written")) << command;
    }
    fs::remove(started);
  }
}

// Two runs into one --out: the second exits 1 naming the folder and the process that holds it,
// and writes nothing (the first run's files are untouched).
TEST(Cli, SecondRunIntoTheSameOutFolderIsRefusedNamingTheOtherProcess) {
  const std::string out = ::testing::TempDir() + "/cli_lock_out";
  fs::remove_all(out);
  std::vector<safeland::ConfigError> errors;
  safeland::LoadOptions options;
  options.plugin_paths = {SAFELAND_TEST_PLUGIN_DIR, SAFELAND_BUILTIN_PLUGIN_DIR};
  auto holder = safeland::Pipeline::loadFromString(kGood, "holder.yaml", options, errors);
  ASSERT_TRUE(holder) << (errors.empty() ? "" : errors[0].format());
  ASSERT_TRUE(holder->openSinks(out).isOk());  // this process holds the folder, as a running `safeland run` would
  const Result r = runCli("run " + writeFile("lock.yaml", kGood) + " --out " + out + " --quiet");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("output directory " + out + " is in use by safeland process " + std::to_string(::getpid())));
  EXPECT_THAT(r.output, HasSubstr("give another --out or wait for that run to end"));
  EXPECT_EQ(fs::file_size(out + "/frames.jsonl"), 0u);  // the holder's (empty so far) log was not touched
  EXPECT_FALSE(fs::exists(out + "/summary.json"));
  ASSERT_TRUE(holder->closeSinks(safeland::RunSummary{}).isOk());
  EXPECT_EQ(runCli("run " + writeFile("lock.yaml", kGood) + " --out " + out + " --quiet").exit_code, 0);
}
