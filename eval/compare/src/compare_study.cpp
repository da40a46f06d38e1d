#include "compare_study.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>

#include <safeland/study.hpp>

namespace safeland::compare {

namespace fs = std::filesystem;
using nlohmann::json;
using safeland::study::finiteOrNull;
using safeland::study::numberOrNaN;

namespace {

constexpr const char* kFramesCsvHeader =
    "scenario,frame,sequence,time_s,detector,status,latency_ms,zones,zone_px,zone_free_px,precision,gt_regions,regions_recalled,recall\n";

json scoreRecord(const FrameScore& s) {
  json outcomes = json::array();
  for (const auto& o : s.outcomes)
    outcomes.push_back(json::array(
        {finiteOrNull(o.diameter_m), finiteOrNull(o.gt_diameter_m), finiteOrNull(o.area_m2), finiteOrNull(o.gt_area_m2), finiteOrNull(o.free_fraction)}));
  return {{"zones", s.zones},
          {"zone_px", s.zone_px},
          {"zone_free_px", s.zone_free_px},
          {"regions", s.regions},
          {"regions_recalled", s.regions_recalled},
          {"region_area_m2", finiteOrNull(s.region_area_m2)},
          {"recalled_area_m2", finiteOrNull(s.recalled_area_m2)},
          {"outcomes", outcomes}};
}

FrameScore scoreFrom(const json& j) {
  FrameScore s;
  j.at("zones").get_to(s.zones);
  j.at("zone_px").get_to(s.zone_px);
  j.at("zone_free_px").get_to(s.zone_free_px);
  j.at("regions").get_to(s.regions);
  j.at("regions_recalled").get_to(s.regions_recalled);
  s.region_area_m2 = numberOrNaN(j.at("region_area_m2"));
  s.recalled_area_m2 = numberOrNaN(j.at("recalled_area_m2"));
  for (const json& o : j.at("outcomes")) {
    ZoneOutcome z;
    z.diameter_m = numberOrNaN(o.at(0));
    z.gt_diameter_m = numberOrNaN(o.at(1));
    z.area_m2 = numberOrNaN(o.at(2));
    z.gt_area_m2 = numberOrNaN(o.at(3));
    z.free_fraction = numberOrNaN(o.at(4));
    s.outcomes.push_back(z);
  }
  return s;
}

}  // namespace

json CompareStudy::toJson() const {
  json dets = json::array();
  for (const auto& d : detectors) dets.push_back({{"name", d.name}, {"plugin", d.plugin}, {"params", d.params}});
  return {{"tool", "compare"},
          {"merge_command", {"safeland-compare", "--merge-shards"}},
          {"pipeline", pipeline_file},
          {"scenarios", scenarios},
          {"max_frames", max_frames},
          {"sets", sets},
          {"min_region_m2", min_region_m2},
          {"threads", threads},
          {"title", title},
          {"source", source},
          {"detectors", dets},
          {"shard", fmt::format("{}/{}", shard_index, shard_count)}};
}

CompareStudy CompareStudy::fromJson(const json& j) {
  if (j.value("tool", std::string()) != "compare") throw std::runtime_error("not the settings of a `safeland compare` study");
  CompareStudy s;
  j.at("pipeline").get_to(s.pipeline_file);
  j.at("scenarios").get_to(s.scenarios);
  j.at("max_frames").get_to(s.max_frames);
  j.at("sets").get_to(s.sets);
  j.at("min_region_m2").get_to(s.min_region_m2);
  j.at("threads").get_to(s.threads);
  j.at("title").get_to(s.title);
  j.at("source").get_to(s.source);
  for (const json& d : j.at("detectors")) s.detectors.push_back({d.at("name").get<std::string>(), d.at("plugin").get<std::string>(), d.at("params").get<std::string>()});
  std::tie(s.shard_index, s.shard_count) = safeland::study::parseShard(j.at("shard").get<std::string>());
  return s;
}

std::vector<std::string> CompareStudy::units() const {
  if (scenarios.empty()) return {"all"};
  std::vector<std::string> names;
  for (const auto& file : scenarios) {
    const std::string stem = fs::path(file).stem().string();
    std::string name = stem;
    for (int k = 2; std::find(names.begin(), names.end(), name) != names.end(); ++k) name = stem + "_" + std::to_string(k);
    names.push_back(name);
  }
  return names;
}

std::vector<std::size_t> CompareStudy::shardPositions() const {
  std::vector<std::size_t> positions(units().size());
  for (std::size_t i = 0; i < positions.size(); ++i) positions[i] = i;
  return safeland::study::shardOf(positions, shard_index, shard_count);
}

std::vector<std::string> CompareStudy::shardUnits() const { return safeland::study::shardOf(units(), shard_index, shard_count); }

json detectorFrameRecord(double latency_ms, bool failed, const FrameScore* score, const std::string& frames_csv_tail) {
  return {{"latency_ms", finiteOrNull(latency_ms)}, {"failed", failed}, {"score", score ? scoreRecord(*score) : json()}, {"row", frames_csv_tail}};
}

json sampleRecord(long long frame, std::int64_t sequence, double time_s, const std::string& jpeg_base64) {
  return {{"frame", frame}, {"sequence", sequence}, {"time_s", time_s}, {"jpeg", jpeg_base64}};
}

RenderedStudy renderStudy(const CompareStudy& study, const std::vector<UnitRecord>& records) {
  RenderedStudy out;
  ReportData& report = out.report;
  const std::size_t n = study.detectors.size();
  std::vector<DetectorAccumulator> total(n);
  std::vector<std::vector<double>> recall_per_frame(n);
  std::string stop_reason;
  out.frames_csv = kFramesCsvHeader;
  for (const auto& [unit, record] : records) {
    try {
      const long long first_frame = out.frames;
      std::vector<DetectorAccumulator> scenario(n);
      for (const json& frame : record->at("frames")) {
        if (frame.size() != n) throw std::runtime_error(fmt::format("a frame has {} detector entries, the study has {} detectors", frame.size(), n));
        for (std::size_t i = 0; i < n; ++i) {
          const json& d = frame[i];
          const bool scored = !d.at("score").is_null();
          const FrameScore score = scored ? scoreFrom(d.at("score")) : FrameScore{};
          const double latency_ms = numberOrNaN(d.at("latency_ms"));
          const bool failed = d.at("failed").get<bool>();
          total[i].add(latency_ms, failed, scored ? &score : nullptr);
          scenario[i].add(latency_ms, failed, scored ? &score : nullptr);
          recall_per_frame[i].push_back(scored ? score.recall() : kNaN);
          out.frames_csv += fmt::format("{},{},{}\n", unit, out.frames, d.at("row").get<std::string>());
        }
        ++out.frames;
      }
      out.frames_without_truth += record->at("without_truth").get<long long>();
      stop_reason = record->at("stop").get<std::string>();
      if (!study.scenarios.empty())
        for (std::size_t i = 0; i < n; ++i) report.per_scenario.push_back({unit, study.detectors[i].name, scenario[i].summary()});
      if (report.sample_jpeg_base64.empty() && record->contains("sample")) {
        const json& s = record->at("sample");
        report.sample_jpeg_base64 = s.at("jpeg").get<std::string>();
        report.sample_caption = fmt::format(
            "frame {} (sequence {}, t = {:.2f} s{}): ground-truth obstacles tinted red; zones drawn in each detector's colour",
            first_frame + s.at("frame").get<long long>(), s.at("sequence").get<std::int64_t>(), s.at("time_s").get<double>(),
            study.scenarios.empty() ? "" : ", scenario " + unit);
      }
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("unit '{}': not a compare record ({})", unit, e.what()));
    }
  }
  report.title = study.title;
  report.pipeline_file = study.pipeline_file;
  report.source = study.source;
  report.frames = out.frames;
  report.min_region_m2 = study.min_region_m2;
  report.stop_reason =
      stop_reason + (out.frames_without_truth ? fmt::format("; {} frames without ground truth", out.frames_without_truth) : "");
  report.scenarios = study.scenarios;
  for (std::size_t i = 0; i < n; ++i) {
    DetectorReport d;
    d.name = study.detectors[i].name;
    d.plugin = study.detectors[i].plugin;
    d.params = study.detectors[i].params;
    d.summary = total[i].summary();
    d.latencies_ms = total[i].latenciesMs();
    d.diameters = total[i].diameters();
    d.recall_per_frame = std::move(recall_per_frame[i]);
    report.detectors.push_back(std::move(d));
  }
  return out;
}

std::string framesCsvPathFor(const std::string& csv_path) { return fs::path(csv_path).replace_extension().string() + "_frames.csv"; }
std::string htmlPathFor(const std::string& csv_path) { return fs::path(csv_path).replace_extension(".html").string(); }

}  // namespace safeland::compare
