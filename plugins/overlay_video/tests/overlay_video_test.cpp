// Tests of safeland.sink.overlay_video through the real loader: the video reopens with OpenCV (and
// ffprobe when installed) with the right size, frame count and rate; the drawing puts zones,
// tracks, the occupancy grid and the decision where they belong (checked on PNG snapshots).
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace fs = std::filesystem;
using safeland::testing::StageHarness;

namespace {

constexpr const char* kType = "safeland.sink.overlay_video";
constexpr int kWidth = 320;
constexpr int kHeight = 240;
const cv::Vec3b kBackground(100, 100, 100);

/// A fresh output folder per test.
fs::path outputDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::temp_directory_path() / ("safeland_overlay_" + std::to_string(getpid()) + "_" + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// One frame of a scene with every stream type, as the runner hands it to sinks.
struct Scene {
  safeland::Frame frame;
  safeland::GroundTruth truth;
  safeland::ZoneList zones;
  safeland::TrackList tracks;
  safeland::OccupancyResult occupancy;
  safeland::Decision decision;
  safeland::FrameRecord record;

  explicit Scene(int sequence, double fps = 10.0) {
    frame.sequence = sequence;
    frame.time_s = sequence / fps;
    frame.image_bgr = cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(kBackground[0], kBackground[1], kBackground[2]));
    frame.intrinsics = safeland::makeIntrinsics(kWidth, kHeight, 300.0);
    frame.rangefinder_altitude_m = 20.0;
    frame.vehicle.valid = true;
    frame.vehicle.position_m = {0, 0, 20};

    truth.valid = true;
    truth.height_m = 20.0;
    truth.metres_per_px = 20.0 / 300.0;
    truth.free_mask = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(255));

    safeland::LandingZone z;
    z.id = 1;
    z.center_px = {160, 120};
    z.radius_px = 40;
    z.diameter_m = 80 * truth.metres_per_px;
    z.area_m2 = M_PI * z.diameter_m * z.diameter_m / 4;
    zones.push_back(z);

    safeland::Track t;
    t.id = 7;
    t.confirmed = true;
    t.box_px = {240, 170, 40, 40};
    t.center_px = {260, 190};
    t.velocity_px_per_s = {-30, 0};
    t.speed_mps = 2.0;
    tracks.push_back(t);

    occupancy.valid = true;
    occupancy.rows = 2;
    occupancy.cols = 2;
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c) {
        safeland::OccupancyCell cell;
        cell.row = r;
        cell.col = c;
        cell.state = r == 0 && c == 0 ? safeland::CellState::kOccupied : safeland::CellState::kFree;
        cell.mean_depth_m = 20.0;
        occupancy.cells.push_back(cell);
      }
    occupancy.freest_cell = 3;
    occupancy.steer_direction_ground = {1, 0};
    occupancy.steer_magnitude = 0.5;
    occupancy.below = safeland::CellState::kFree;

    decision.state = safeland::MissionState::kDescend;
    decision.reason = "zone 1 clear: no object reaches it within 20 s of the drone";
    decision.has_target = true;
    decision.target = z;

    using safeland::StreamType;
    record.sequence = frame.sequence;
    record.time_s = frame.time_s;
    record.streams = {{"camera.frame", StreamType::kFrame, true, "", &frame},
                      {"camera.truth", StreamType::kGroundTruth, true, "", &truth},
                      {"zones.zones", StreamType::kZones, true, "", &zones},
                      {"tracker.tracks", StreamType::kTracks, true, "", &tracks},
                      {"grid.occupancy", StreamType::kOccupancy, true, "", &occupancy},
                      {"mission.decision", StreamType::kDecision, true, "", &decision}};
  }
};

struct VideoFacts {
  int frames = 0;
  int width = 0;
  int height = 0;
  double fps = 0;
};

VideoFacts readBack(const fs::path& path) {
  VideoFacts facts;
  cv::VideoCapture cap(path.string());
  if (!cap.isOpened()) return facts;
  facts.width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
  facts.height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
  facts.fps = cap.get(cv::CAP_PROP_FPS);
  cv::Mat image;
  while (cap.read(image)) ++facts.frames;
  return facts;
}

/// Run ffprobe if installed; returns its one-line csv output, or nullopt when ffprobe is absent.
std::optional<std::string> ffprobe(const fs::path& path) {
  if (std::system("command -v ffprobe > /dev/null 2>&1") != 0) return std::nullopt;
  const std::string cmd = "ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                          "stream=codec_name,width,height,nb_read_frames -of csv=p=0 '" + path.string() + "' 2>&1";
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  if (!pipe) return std::string("popen failed");
  std::array<char, 256> buffer{};
  while (fgets(buffer.data(), buffer.size(), pipe.get())) out += buffer.data();
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}

void runFrames(safeland::SinkStage& sink, const fs::path& dir, int count) {
  ASSERT_TRUE(sink.open({"test.yaml", dir.string()}).isOk());
  for (int i = 0; i < count; ++i) {
    Scene scene(i);
    const auto status = sink.write(scene.record);
    ASSERT_TRUE(status.isOk()) << status.message();
  }
  ASSERT_TRUE(sink.close({}).isOk());
}

/// Brightest value of channel `ch` minus the mean of the other two, in a small window: finds a line
/// of a known colour despite antialiasing.
int colourPeak(const cv::Mat& image, cv::Point p, int ch, int half = 2) {
  int best = -255;
  for (int y = std::max(0, p.y - half); y <= std::min(image.rows - 1, p.y + half); ++y)
    for (int x = std::max(0, p.x - half); x <= std::min(image.cols - 1, p.x + half); ++x) {
      const cv::Vec3b v = image.at<cv::Vec3b>(y, x);
      const int others = (v[0] + v[1] + v[2] - v[ch]) / 2;
      best = std::max(best, v[ch] - others);
    }
  return best;
}

/// Each test writes into its own folder, removed again when the test passed.
class OverlayVideo : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = outputDir(); }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_;
};

}  // namespace

TEST_F(OverlayVideo, Mp4ReopensWithOpenCvAndFfprobe) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"file", std::string("run.mp4")}});
  runFrames(*sink, dir, 12);
  fs::path video = dir / "run.mp4";
  if (!fs::exists(video)) video = dir / "run.avi";  // the documented fallback when mp4v is missing
  ASSERT_TRUE(fs::exists(video));
  const VideoFacts facts = readBack(video);
  EXPECT_EQ(facts.frames, 12);
  EXPECT_EQ(facts.width, kWidth);
  EXPECT_EQ(facts.height, kHeight);
  EXPECT_NEAR(facts.fps, 10.0, 0.01);  // learnt from the frame times 0.1 s apart
  const auto probe = ffprobe(video);
  if (!probe) {
    std::printf("ffprobe not installed (Debian package ffmpeg): ffprobe check skipped\n");
    return;
  }
  // codec_name,width,height,nb_read_frames
  EXPECT_NE(probe->find(",320,240,12"), std::string::npos) << *probe;
}

TEST_F(OverlayVideo, ScaleAndSnapshots) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(
      kType, {{"file", std::string("small.avi")}, {"scale", 0.5}, {"snapshot_every", 4LL}, {"fps", 25.0}});
  runFrames(*sink, dir, 9);
  const VideoFacts facts = readBack(dir / "small.avi");
  EXPECT_EQ(facts.frames, 9);
  EXPECT_EQ(facts.width, kWidth / 2);
  EXPECT_EQ(facts.height, kHeight / 2);
  EXPECT_NEAR(facts.fps, 25.0, 0.01);
  // Snapshots of frames 0, 4 and 8, at the video's size.
  int snapshots = 0;
  for (const auto& entry : fs::directory_iterator(dir / "snapshots")) {
    ++snapshots;
    EXPECT_EQ(cv::imread(entry.path().string()).size(), cv::Size(kWidth / 2, kHeight / 2));
  }
  EXPECT_EQ(snapshots, 3);
  EXPECT_TRUE(fs::exists(dir / "snapshots" / "frame_000004.png"));
}

TEST_F(OverlayVideo, DrawsEveryStreamWhereItBelongs) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"video", false}, {"snapshot_every", 1LL}, {"grid_alpha", 0.25}});
  runFrames(*sink, dir, 1);
  const cv::Mat image = cv::imread((dir / "snapshots" / "frame_000000.png").string());
  ASSERT_EQ(image.size(), cv::Size(kWidth, kHeight));

  // Zone circle (first palette colour: green) on its rim, left and bottom of the centre (160, 120).
  EXPECT_GT(colourPeak(image, {120, 120}, 1), 120);
  EXPECT_GT(colourPeak(image, {160, 160}, 1), 120);
  // Track box (red) on its left edge, below its label.
  EXPECT_GT(colourPeak(image, {240, 200}, 2), 120);
  // Occupancy fill: an occupied cell (top-left) is tinted red, a free cell green, by alpha 0.25 of
  // the cell colour over the background: 0.75 * 100 + 0.25 * colour.
  const cv::Vec3b occupied = image.at<cv::Vec3b>(100, 40);  // inside cell (0,0), clear of labels
  EXPECT_NEAR(occupied[2], 0.75 * 100 + 0.25 * 230, 3);
  EXPECT_NEAR(occupied[1], 0.75 * 100, 3);
  const cv::Vec3b free_cell = image.at<cv::Vec3b>(140, 60);  // inside cell (1,0)
  EXPECT_NEAR(free_cell[1], 0.75 * 100 + 0.25 * 200, 3);
  EXPECT_NEAR(free_cell[2], 0.75 * 100, 3);
  // Guidance arrow (yellow: blue channel low) to the right of the image centre, along +x.
  const cv::Vec3b arrow = image.at<cv::Vec3b>(120, 175);
  EXPECT_GT(arrow[1], 200);
  EXPECT_GT(arrow[2], 200);
  EXPECT_LT(arrow[0], 80);
  // Decision state text (DESCEND, green) in the top-left corner.
  EXPECT_GT(colourPeak(image(cv::Rect(0, 0, 120, 30)), {60, 15}, 1, 60), 120);
}

TEST_F(OverlayVideo, TruthTintMarksObstaclePixels) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(
      kType, {{"video", false}, {"snapshot_every", 1LL}, {"draw_truth", true}, {"occupancy_streams", std::string("none")},
              {"zones_streams", std::string("none")}});
  ASSERT_TRUE(sink->open({"test.yaml", dir.string()}).isOk());
  Scene scene(0);
  scene.truth.free_mask(cv::Rect(200, 40, 40, 40)).setTo(0);
  ASSERT_TRUE(sink->write(scene.record).isOk());
  ASSERT_TRUE(sink->close({}).isOk());
  const cv::Mat image = cv::imread((dir / "snapshots" / "frame_000000.png").string());
  const cv::Vec3b tinted = image.at<cv::Vec3b>(60, 220);
  EXPECT_NEAR(tinted[2], 0.65 * 100 + 0.35 * 255, 3);
  EXPECT_NEAR(tinted[1], 0.65 * 100, 3);
  const cv::Vec3b untouched = image.at<cv::Vec3b>(60, 280);
  EXPECT_EQ(untouched, kBackground);
}

TEST_F(OverlayVideo, FallsBackToMjpgAviWhenTheContainerCannotBeOpened) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"file", std::string("clip.notacontainer")}});
  runFrames(*sink, dir, 3);
  EXPECT_FALSE(fs::exists(dir / "clip.notacontainer"));
  ASSERT_TRUE(fs::exists(dir / "clip.avi"));
  EXPECT_EQ(readBack(dir / "clip.avi").frames, 3);
}

TEST_F(OverlayVideo, SingleFrameRunIsFlushedOnClose) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"file", std::string("one.avi")}});
  runFrames(*sink, dir, 1);
  const VideoFacts facts = readBack(dir / "one.avi");
  EXPECT_EQ(facts.frames, 1);
  EXPECT_NEAR(facts.fps, 30.0, 0.01);
}

TEST_F(OverlayVideo, MissingFramesBecomePlaceholdersOnceTheSizeIsKnown) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"file", std::string("gaps.avi")}, {"fps", 10.0}});
  ASSERT_TRUE(sink->open({"test.yaml", dir.string()}).isOk());
  Scene broken(0);
  broken.record.streams[0].valid = false;
  broken.record.streams[0].error = "camera failed";
  EXPECT_TRUE(sink->write(broken.record).isOk());  // before any frame: nothing to size a placeholder
  Scene good(1);
  EXPECT_TRUE(sink->write(good.record).isOk());
  Scene broken2(2);
  broken2.record.streams[0].valid = false;
  EXPECT_TRUE(sink->write(broken2.record).isOk());
  ASSERT_TRUE(sink->close({}).isOk());
  EXPECT_EQ(readBack(dir / "gaps.avi").frames, 2);
}

TEST_F(OverlayVideo, RejectsBadInputAndConfiguration) {
  const fs::path& dir = dir_;
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"video", false}, {"snapshot_every", 1LL}});
  ASSERT_TRUE(sink->open({"test.yaml", dir.string()}).isOk());
  Scene scene(0);
  cv::cvtColor(scene.frame.image_bgr, scene.frame.image_bgr, cv::COLOR_BGR2GRAY);
  const auto status = sink->write(scene.record);
  EXPECT_EQ(status.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(status.message().find("CV_8UC3"), std::string::npos) << status.message();
  EXPECT_TRUE(sink->close({}).isOk());
  EXPECT_THROW(StageHarness::create<safeland::SinkStage>(kType, {{"video", false}}), std::runtime_error);
  EXPECT_THROW(StageHarness::create<safeland::SinkStage>(kType, {{"codec", std::string("h265")}}), std::runtime_error);
}

// The video and the snapshots stay inside the output directory, and a planted link is not followed.
TEST_F(OverlayVideo, RefusesFilesOutsideTheOutputDirectoryAndSymbolicLinks) {
  const auto configureError = [](const std::map<std::string, safeland::ParamValue>& params) {
    try {
      StageHarness::create<safeland::SinkStage>(kType, params);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(configureError({{"file", std::string("../run.mp4")}}).find("file '../run.mp4' leaves the output directory"), std::string::npos);
  EXPECT_NE(configureError({{"file", std::string("/tmp/run.mp4")}}).find("is an absolute path"), std::string::npos);
  EXPECT_NE(configureError({{"video", false}, {"snapshot_every", 1LL}, {"snapshot_dir", std::string("../x")}}).find("snapshot_dir"),
            std::string::npos);
  const fs::path victim = dir_ / "victim.txt";
  std::ofstream(victim) << "keep me\n";
  fs::create_symlink(victim, dir_ / "run.avi");
  auto sink = StageHarness::create<safeland::SinkStage>(kType, {{"file", std::string("run.avi")}, {"fps", 10.0}});
  ASSERT_TRUE(sink->open({"test.yaml", dir_.string()}).isOk());
  Scene scene(0);
  const auto status = sink->write(scene.record);
  EXPECT_FALSE(status.isOk());
  EXPECT_NE(status.message().find("symbolic link"), std::string::npos) << status.message();
  sink->close({});
  std::ifstream in(victim);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "keep me");
}

TEST_F(OverlayVideo, ZoneLabelsCanBeLimited) {
  // The label of the zone at (160, 120), r = 40, sits on a dark panel from x = 138 at y ~ 106..119.
  auto snapshot = [&](long long labels, const std::string& sub) {
    auto sink = StageHarness::create<safeland::SinkStage>(
        kType, {{"video", false}, {"snapshot_every", 1LL}, {"zone_labels", labels}, {"snapshot_dir", sub},
                {"occupancy_streams", std::string("none")}, {"decision_streams", std::string("none")}});
    EXPECT_TRUE(sink->open({"test.yaml", dir_.string()}).isOk());
    Scene scene(0);
    EXPECT_TRUE(sink->write(scene.record).isOk());
    EXPECT_TRUE(sink->close({}).isOk());
    return cv::imread((dir_ / sub / "frame_000000.png").string());
  };
  const cv::Mat labelled = snapshot(-1, "all");
  const cv::Mat bare = snapshot(0, "none");
  ASSERT_FALSE(labelled.empty());
  ASSERT_FALSE(bare.empty());
  EXPECT_EQ(labelled.at<cv::Vec3b>(110, 139), cv::Vec3b(30, 30, 30));
  EXPECT_EQ(bare.at<cv::Vec3b>(110, 139), kBackground);
}
