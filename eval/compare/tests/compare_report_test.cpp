// The compare report: content, self-containment, CSV, and rendering in headless Chromium (Debian's
// `chromium` package). The browser tests skip with a message when chromium is not installed.
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "compare_report.hpp"

namespace fs = std::filesystem;
using namespace safeland::compare;

namespace {

/// Three detectors with distinct, known numbers (one name needs HTML escaping).
ReportData sampleReport() {
  ReportData data;
  data.pipeline_file = "configs/compare_detectors.yaml";
  data.command_line = "safeland compare configs/compare_detectors.yaml";
  data.generated_utc = "2026-01-01 00:00:00 UTC";
  data.source = "camera (safeland.source.sim_scene)";
  data.frames = 50;
  data.stop_reason = "max frames reached";
  const char* names[] = {"canny", "depth<&>", "plane"};
  for (int i = 0; i < 3; ++i) {
    DetectorReport d;
    d.name = names[i];
    d.plugin = "safeland.detector.x" + std::to_string(i);
    d.params = i == 0 ? "canny_low: 50, canny_high: 150" : "";
    d.summary.frames = 50;
    d.summary.scored_frames = 50;
    d.summary.zones = 100 + i;
    d.summary.zones_per_frame = (100.0 + i) / 50;
    d.summary.precision = 0.9 - 0.1 * i;
    d.summary.clean_zone_rate = 0.8 - 0.1 * i;
    d.summary.recall = 0.5 + 0.1 * i;
    d.summary.recall_area = 0.6 + 0.1 * i;
    d.summary.diameter_error_mean_pct = 5.0 + i;
    d.summary.diameter_error_median_pct = 4.0 + i;
    d.summary.diameter_bias_m = -0.2 * i;
    d.summary.area_error_mean_pct = 10.0 + i;
    d.summary.latency_median_ms = 2.0 + 3 * i;
    d.summary.latency_p99_ms = 4.0 + 3 * i;
    for (int f = 0; f < 50; ++f) {
      d.latencies_ms.push_back(2.0 + 3 * i + 0.05 * f);
      d.recall_per_frame.push_back(f % 10 == 9 ? std::nan("") : 0.5 + 0.1 * i);
      d.diameters.emplace_back(3.0 + 0.1 * f, 3.2 + 0.1 * f);
    }
    data.detectors.push_back(d);
  }
  return data;
}

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + what.size())) ++n;
  return n;
}

std::string run(const std::string& cmd) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  if (!pipe) return out;
  std::array<char, 4096> buffer{};
  std::size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe.get())) > 0) out.append(buffer.data(), n);
  return out;
}

/// The chromium binary: $SAFELAND_CHROMIUM, else chromium or chromium-browser on PATH; empty if none.
std::string findChromium() {
  if (const char* env = std::getenv("SAFELAND_CHROMIUM"); env && *env) return env;
  for (const char* name : {"chromium", "chromium-browser"}) {
    std::string path = run(std::string("command -v ") + name + " 2>/dev/null");
    while (!path.empty() && (path.back() == '\n' || path.back() == ' ')) path.pop_back();
    if (!path.empty()) return path;
  }
  return {};
}

/// Headless, offline, throw-away profile; `mode` is --dump-dom or --screenshot=...
std::string chromiumCommand(const std::string& chromium, const fs::path& profile, const std::string& mode, const fs::path& html) {
  return "timeout 90 '" + chromium + "' --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --disable-quic --no-first-run "
         "--disable-background-networking --disable-component-update --disable-sync --disable-extensions "
         "--hide-scrollbars --window-size=1400,3200 --user-data-dir='" + profile.string() + "' " + mode + " 'file://" +
         fs::absolute(html).string() + "' 2>/dev/null";
}

class CompareReport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("safeland_compare_report_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "profile");
    html_path_ = dir_ / "compare.html";
    std::ofstream(html_path_) << renderHtml(sampleReport());
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_, html_path_;
};

}  // namespace

TEST_F(CompareReport, HtmlHasTheTableThePlotsAndNothingExternal) {
  const std::string html = renderHtml(sampleReport());
  EXPECT_EQ(countOf(html, "<tr data-detector="), 3u);
  EXPECT_EQ(countOf(html, "<svg class=\"plot\""), 6u);
  EXPECT_NE(html.find("depth&lt;&amp;&gt;"), std::string::npos);
  EXPECT_EQ(html.find("depth<&>"), std::string::npos);
  // Self-contained: nothing to fetch.
  for (const char* external : {"http://", "https://", "<link", "@import", "src=\"/", "url("}) EXPECT_EQ(html.find(external), std::string::npos) << external;
  // Best precision (0.9, canny) and best latency (2 ms, canny) are marked.
  EXPECT_NE(html.find("<td class=\"best\">0.900</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"best\">2.00</td>"), std::string::npos);
  // One bar per detector and metric in the quality chart (4 metrics x 3 detectors).
  const std::size_t quality = html.find("id=\"quality\"");
  const std::size_t quality_end = html.find("</svg>", quality);
  EXPECT_EQ(countOf(html.substr(quality, quality_end - quality), "class=\"bar\""), 12u);
}

TEST_F(CompareReport, CsvHasOneRowPerDetectorWithItsNumbers) {
  const std::string csv = renderSummaryCsv(sampleReport());
  std::istringstream in(csv);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("scenario,detector,plugin,params,frames,", 0), 0u);
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    // params with commas are quoted; the precision column follows zones_per_frame.
    if (rows == 1) {
      EXPECT_NE(line.find("all,canny,safeland.detector.x0,\"canny_low: 50, canny_high: 150\",50,0,50,100,2,0.9,0.8,"), std::string::npos) << line;
    }
  }
  EXPECT_EQ(rows, 3);
}

TEST_F(CompareReport, RendersTablesAndPlotsInHeadlessChromium) {
  const std::string chromium = findChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed (Debian package chromium): browser test skipped";
  const std::string dom = run(chromiumCommand(chromium, dir_ / "profile", "--dump-dom", html_path_));
  ASSERT_FALSE(dom.empty()) << "chromium printed no DOM";
  // The page's inline check ran in the browser and measured the laid-out elements.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-render-check=\"svgs=(\\d+) visible=(\\d+) marks=(\\d+) rows=(\\d+) rows_visible=(\\d+)\"")))
      << dom.substr(0, 400);
  EXPECT_EQ(std::stoi(m[1]), 6);                     // plots in the DOM
  EXPECT_EQ(std::stoi(m[2]), 6);                     // each laid out larger than 100 x 100 px
  EXPECT_GE(std::stoi(m[3]), 12 + 6 + 6 + 3 + 3);    // bars (quality, latency, size) + CDF lines + recall lines
  EXPECT_EQ(std::stoi(m[4]), 3);                     // table rows
  EXPECT_EQ(std::stoi(m[5]), 3);                     // each with a height
  EXPECT_NE(dom.find("depth&lt;&amp;&gt;"), std::string::npos);
}

TEST_F(CompareReport, ScreenshotShowsThePlotColours) {
  const std::string chromium = findChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed (Debian package chromium): browser test skipped";
  const fs::path png = dir_ / "shot.png";
  run(chromiumCommand(chromium, dir_ / "profile", "--screenshot='" + png.string() + "'", html_path_));
  const cv::Mat shot = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(shot.empty()) << "no screenshot written";
  EXPECT_EQ(shot.cols, 1400);
  // The quality chart's first bar colour (#4c72b0) and the first detector's line colour (#0072b2)
  // must be painted over a good number of pixels: the SVG really rasterised.
  auto count = [&](cv::Vec3b bgr) {
    int n = 0;
    for (int y = 0; y < shot.rows; ++y)
      for (int x = 0; x < shot.cols; ++x) {
        const cv::Vec3b p = shot.at<cv::Vec3b>(y, x);
        if (std::abs(p[0] - bgr[0]) <= 6 && std::abs(p[1] - bgr[1]) <= 6 && std::abs(p[2] - bgr[2]) <= 6) ++n;
      }
    return n;
  };
  EXPECT_GT(count({0xb0, 0x72, 0x4c}), 2000);
  EXPECT_GT(count({0xb2, 0x72, 0x00}), 200);
  cv::Scalar mean, stddev;
  cv::meanStdDev(shot, mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 10.0);  // not a blank page
}
