// The journal records of a compare study (compare_study.hpp): replayed, they give what the
// accumulators give when fed directly, through JSON and back (NaN included); unit names and shards.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "compare_study.hpp"

using namespace safeland::compare;
using nlohmann::json;

namespace {

FrameScore makeScore(int k) {
  FrameScore s;
  s.zones = 2;
  s.zone_px = 1000 + 37 * k;
  s.zone_free_px = 900 + 11 * k;
  s.regions = 3 + k;
  s.regions_recalled = 1 + k % 2;
  s.region_area_m2 = 12.345678901234567 * (k + 1);
  s.recalled_area_m2 = 4.1 / 3.0 * (k + 1);
  s.outcomes.push_back({2.0 + 0.1 / 3.0 * k, 2.2, 3.1415926535 * k, 3.8, 1.0});
  s.outcomes.push_back({kNaN, 0.0, 1.0, 0.0, 0.25 + k / 7.0});  // a zone without a size, centred on an obstacle
  return s;
}

}  // namespace

TEST(CompareStudy, RecordsReplayedGiveTheDirectSums) {
  CompareStudy study;
  study.scenarios = {"a/rural.yaml", "b/rural.yaml", "urban.yaml"};
  study.detectors = {{"d0", "plugin.x", ""}, {"d1", "plugin.y", "k: 1"}};
  ASSERT_EQ(study.units(), (std::vector<std::string>{"rural", "rural_2", "urban"}));

  // Two scenarios of three frames; d1 fails on one frame and has no latency on another.
  std::vector<DetectorAccumulator> direct(2);
  std::vector<json> records;
  for (int scenario = 0; scenario < 2; ++scenario) {
    json frames = json::array();
    for (int f = 0; f < 3; ++f) {
      const int k = 3 * scenario + f;
      json frame = json::array();
      for (int d = 0; d < 2; ++d) {
        const double latency_ms = d == 1 && k == 4 ? kNaN : 1.0 / (k + 1) + d;
        const bool failed = d == 1 && k == 2;
        const FrameScore score = makeScore(k + d);
        direct[d].add(latency_ms, failed, failed ? nullptr : &score);
        frame.push_back(detectorFrameRecord(latency_ms, failed, failed ? nullptr : &score, "row" + std::to_string(k)));
      }
      frames.push_back(frame);
    }
    // Through text, as the journal holds it.
    records.push_back(json::parse(json{{"frames", frames}, {"without_truth", scenario}, {"stop", "end of stream"}}.dump()));
  }
  records[1]["sample"] = sampleRecord(2, 77, 1.5, "SkFQRw==");
  const RenderedStudy out = renderStudy(study, {{"rural", &records[0]}, {"urban", &records[1]}});

  ASSERT_EQ(out.report.detectors.size(), 2u);
  for (int d = 0; d < 2; ++d) {
    const DetectorSummary want = direct[d].summary(), got = out.report.detectors[d].summary;
    EXPECT_EQ(got.frames, 6);
    EXPECT_EQ(got.failures, want.failures);
    EXPECT_EQ(got.zones, want.zones);
    EXPECT_EQ(got.regions_recalled, want.regions_recalled);
    EXPECT_EQ(got.zones_on_obstacle, want.zones_on_obstacle);
    EXPECT_EQ(got.precision, want.precision);  // exactly: doubles survive the JSON text
    EXPECT_EQ(got.recall_area, want.recall_area);
    EXPECT_EQ(got.diameter_error_mean_pct, want.diameter_error_mean_pct);
    EXPECT_EQ(got.area_error_median_pct, want.area_error_median_pct);
    EXPECT_EQ(got.latency_median_ms, want.latency_median_ms);
    EXPECT_EQ(got.latency_p99_ms, want.latency_p99_ms);
    EXPECT_EQ(std::isnan(got.latency_mean_ms), std::isnan(want.latency_mean_ms));  // d1 has a NaN latency
  }
  EXPECT_TRUE(std::isnan(out.report.detectors[1].summary.latency_mean_ms));
  EXPECT_EQ(out.report.detectors[1].recall_per_frame.size(), 6u);
  EXPECT_TRUE(std::isnan(out.report.detectors[1].recall_per_frame[2]));  // the failed frame
  ASSERT_EQ(out.report.per_scenario.size(), 4u);
  EXPECT_EQ(out.report.per_scenario[2].scenario, "urban");
  EXPECT_EQ(out.report.per_scenario[2].summary.frames, 3);
  EXPECT_EQ(out.frames_without_truth, 1);
  EXPECT_EQ(out.report.stop_reason, "end of stream; 1 frames without ground truth");
  // Frame indices run over the study; the sample's is its scenario's own plus the frames before.
  EXPECT_NE(out.frames_csv.find("\nurban,5,row5\n"), std::string::npos) << out.frames_csv;
  EXPECT_EQ(out.report.sample_jpeg_base64, "SkFQRw==");
  EXPECT_EQ(out.report.sample_caption.rfind("frame 5 (sequence 77, t = 1.50 s, scenario urban)", 0), 0u) << out.report.sample_caption;
}

TEST(CompareStudy, SettingsShardsAndBadRecords) {
  CompareStudy study;
  study.pipeline_file = "p.yaml";
  study.scenarios = {"s1.yaml", "s2.yaml", "s3.yaml", "s4.yaml", "s5.yaml"};
  study.detectors = {{"d", "plugin.x", "a: 1"}};
  study.shard_index = 2;
  study.shard_count = 3;
  const CompareStudy back = CompareStudy::fromJson(study.toJson());
  EXPECT_EQ(back.toJson(), study.toJson());
  EXPECT_EQ(back.shardUnits(), (std::vector<std::string>{"s2", "s5"}));
  EXPECT_EQ(back.shardPositions(), (std::vector<std::size_t>{1, 4}));
  EXPECT_THROW(CompareStudy::fromJson({{"tool", "eval-zones"}}), std::exception);

  const json bad = {{"frames", json::array({json::array()})}, {"without_truth", 0}, {"stop", "end of stream"}};  // no detector entry
  try {
    renderStudy(study, {{"s2", &bad}});
    ADD_FAILURE() << "a record without the study's detectors was replayed";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("unit 's2'"), std::string::npos) << e.what();
  }
}
