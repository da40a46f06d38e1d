// `safeland compare PIPELINE.yaml`: runs every detector stage of a pipeline on exactly the same frames
// (one source; each frame goes through all detectors) and scores them against the source's ground
// truth. Writes compare.csv (one row per detector), compare_frames.csv (per frame and detector) and
// compare.html (self-contained report with inline SVG plots). See docs/compare.md.
// A study of scenarios (--scenario) runs in pieces: --shard K/N, --resume, and
//   safeland compare --merge-shards a/compare.csv b/compare.csv ... --csv all/compare.csv
// (what `safeland eval merge` runs): every finished scenario is a journal record (compare_study.hpp)
// from which the outputs are rendered, so shards merged and a resumed run write what one run writes.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/exit_codes.hpp>
#include <safeland/framework/pipeline.hpp>
#include <safeland/input_files.hpp>
#include <safeland/study.hpp>

#include "compare_metrics.hpp"
#include "compare_report.hpp"
#include "compare_study.hpp"

namespace fs = std::filesystem;
using namespace safeland;
using namespace safeland::compare;
namespace study = safeland::study;

namespace {

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

int reportErrors(const std::vector<ConfigError>& errors) {
  for (const auto& e : errors) std::cerr << e.format() << "\n";
  std::cerr << fmt::format("{} error{}\n", errors.size(), errors.size() == 1 ? "" : "s");
  return kExitConfig;
}

std::string yamlInline(const YAML::Node& node) {
  if (node.IsScalar()) return node.Scalar();
  YAML::Emitter out;
  out << YAML::Flow << node;
  return out.c_str();
}

/// The parameters a stage sets in the pipeline file, then the --set overrides for it ("k: v, ...").
std::string stageParams(const std::string& pipeline_file, const std::string& stage, const std::vector<std::string>& sets) {
  std::map<std::string, std::string> values;
  // The pipeline loaded already (through the same file check), so a refused read or a parse error
  // here only loses the file's part of the parameter column.
  std::string file_text;
  if (readRegularFile(pipeline_file, kMaxPipelineFileBytes, "pipeline", file_text).isOk()) {
    try {
      const YAML::Node root = YAML::Load(file_text);
      const YAML::Node params = root["stages"][stage]["params"];
      if (params && params.IsMap())
        for (const auto& kv : params) values[kv.first.as<std::string>()] = yamlInline(kv.second);
    } catch (const std::exception&) {
    }
  }
  for (const auto& s : sets) {
    const auto dot = s.find('.'), eq = s.find('=');
    if (dot == std::string::npos || eq == std::string::npos || dot > eq || s.substr(0, dot) != stage) continue;
    values[s.substr(dot + 1, eq - dot - 1)] = s.substr(eq + 1);
  }
  std::string text;
  for (const auto& [k, v] : values) text += (text.empty() ? "" : ", ") + k + ": " + v;
  return text;
}

std::string utcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return buf;
}

/// One frame of a scenario kept for the report's picture: image, truth mask and every detector's zones.
struct Sample {
  bool valid = false;
  long long index = 0;
  std::int64_t sequence = 0;
  double time_s = 0.0;
  cv::Mat image, free_mask;
  std::vector<ZoneList> zones;
};

std::string renderSample(const Sample& sample, const std::vector<std::string>& detectors) {
  if (!sample.valid || sample.image.empty()) return {};
  cv::Mat canvas = sample.image.clone();
  if (!sample.free_mask.empty() && sample.free_mask.size() == canvas.size()) {
    cv::Mat tinted = canvas.clone();
    tinted.setTo(cv::Scalar(0, 0, 255), sample.free_mask == 0);
    cv::addWeighted(tinted, 0.35, canvas, 0.65, 0.0, canvas);
  }
  const int thickness = std::max(1, canvas.cols / 400);
  for (std::size_t i = 0; i < sample.zones.size() && i < detectors.size(); ++i) {
    int b, g, r;
    detectorColourBgr(i, b, g, r);
    for (const auto& z : sample.zones[i]) {
      const cv::Point c(static_cast<int>(std::lround(z.center_px.x)), static_cast<int>(std::lround(z.center_px.y)));
      cv::circle(canvas, c, std::max(1, static_cast<int>(std::lround(z.radius_px))), cv::Scalar(b, g, r), thickness + 1, cv::LINE_AA);
      cv::drawMarker(canvas, c, cv::Scalar(b, g, r), cv::MARKER_CROSS, 8 + 2 * thickness, thickness);
    }
  }
  if (canvas.cols > 960) cv::resize(canvas, canvas, cv::Size(960, canvas.rows * 960 / canvas.cols), 0, 0, cv::INTER_AREA);
  std::vector<unsigned char> jpeg;
  if (!cv::imencode(".jpg", canvas, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85})) return {};
  return base64(jpeg);
}

struct Options {
  std::string pipeline_file;
  std::string out_dir = "compare_out";
  long long max_frames = -1;
  std::vector<std::string> sets;
  std::vector<std::string> plugin_paths;
  std::vector<std::string> allowed_plugin_paths;
  std::vector<std::string> scenarios;
  std::vector<std::string> only_detectors;
  double min_region_m2 = 3.0;
  std::string title = "safeland detector comparison";
  bool quiet = false;
  int threads = 1;  // serial by default: the report's per-detector latencies stay comparable with earlier reports
  std::string shard = "1/1";
  bool resume = false;
  std::vector<std::string> merge_inputs;
  std::string merge_csv;
};

/// The short table on stdout.
void printTable(const ReportData& report) {
  std::cout << fmt::format("{:<16} {:>7} {:>6} {:>9} {:>7} {:>7} {:>9} {:>9} {:>10} {:>9}\n", "detector", "frames", "fail", "precision",
                           "clean", "recall", "diam.err%", "area.err%", "lat.med ms", "lat.p99");
  for (const auto& d : report.detectors) {
    const auto& x = d.summary;
    auto f = [](double v, int decimals) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, decimals) : std::string("n/a"); };
    std::cout << fmt::format("{:<16} {:>7} {:>6} {:>9} {:>7} {:>7} {:>9} {:>9} {:>10} {:>9}\n", d.name, x.frames, x.failures, f(x.precision, 3),
                             f(x.clean_zone_rate, 3), f(x.recall, 3), f(x.diameter_error_mean_pct, 1), f(x.area_error_mean_pct, 1),
                             f(x.latency_median_ms, 2), f(x.latency_p99_ms, 2));
  }
}

/// Renders the records (in the study's order) and writes compare.csv, compare_frames.csv,
/// compare.html and the study's settings and journal (only the `finished` units), then prints the
/// table. One run, a resumed run and a merge of shards all end here.
void writeStudy(const CompareStudy& compare_study, const nlohmann::json& settings, const study::Records& finished,
                const std::vector<UnitRecord>& records, const std::string& csv_path, const std::string& command_line) {
  RenderedStudy rendered = renderStudy(compare_study, records);
  rendered.report.command_line = command_line;
  rendered.report.generated_utc = utcNow();
  if (!csv_path.empty()) {
    study::writeWhole(framesCsvPathFor(csv_path), rendered.frames_csv);
    study::writeWhole(htmlPathFor(csv_path), renderHtml(rendered.report));
    study::writeFinished(csv_path, settings, finished, compare_study.units(), renderSummaryCsv(rendered.report));
  }
  printTable(rendered.report);
  if (!csv_path.empty()) std::cout << fmt::format("wrote {}, {}, {}\n", csv_path, framesCsvPathFor(csv_path), htmlPathFor(csv_path));
  if (rendered.frames > 0 && rendered.frames_without_truth == rendered.frames)
    std::cerr << "warning: the source gave no ground truth: only latency is reported\n";
}

/// `--merge-shards a/compare.csv b/compare.csv ... [--csv all/compare.csv]` (what `safeland eval
/// merge` runs): the outputs of one run of the whole study, rebuilt from the shards' journals.
int mergeShards(const std::vector<std::string>& inputs, const std::string& csv_path, const std::string& command_line) {
  const study::Merged merged =
      study::mergeShards(inputs, [](const nlohmann::json& settings) { return CompareStudy::fromJson(settings).shardUnits(); });
  const CompareStudy compare_study = CompareStudy::fromJson(merged.settings);
  std::vector<UnitRecord> records;
  for (const auto& unit : compare_study.units())
    if (auto it = merged.records.find(unit); it != merged.records.end()) records.emplace_back(unit, &it->second);
  if (!csv_path.empty() && fs::path(csv_path).has_parent_path()) fs::create_directories(fs::path(csv_path).parent_path());
  writeStudy(compare_study, merged.settings, merged.records, records, csv_path, command_line);
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{"safeland compare: run several detectors on the same frames and score them against ground truth"};
  auto* pipeline_option =
      app.add_option("pipeline", opt.pipeline_file, "pipeline YAML with one source (with ground truth) and several detector stages");
  app.add_option("--out", opt.out_dir, "output directory for compare.csv, compare_frames.csv, compare.html")->capture_default_str();
  app.add_option("--max-frames", opt.max_frames, "stop after this many frames (per scenario)");
  app.add_option("--set", opt.sets, "override a parameter: stage.param=value (repeatable)")->allow_extra_args(false);
  app.add_option("--plugin-path", opt.plugin_paths, "extra plugin directory, searched first (repeatable)")->allow_extra_args(false);
  app.add_option("--allow-plugin-path", opt.allowed_plugin_paths,
                 "let the pipeline file's plugin_paths name this folder although it lies outside the file's folder tree (repeatable)")
      ->allow_extra_args(false);
  app.add_option("--scenario", opt.scenarios, "run once per scenario file, setting <source>.scenario (repeatable)")->allow_extra_args(false);
  app.add_option("--detectors", opt.only_detectors, "compare only these detector stages (comma separated)")->delimiter(',')->allow_extra_args(false);
  app.add_option("--min-region-m2", opt.min_region_m2, "smallest ground-truth free region counted for recall")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--title", opt.title, "report title");
  app.add_option("--threads", opt.threads, "graph threads: the detectors of a frame run at once (faster; their latencies then include OpenCV on one thread each)")
      ->check(CLI::Range(1, kMaxGraphThreads))->capture_default_str();
  app.add_flag("--quiet,-q", opt.quiet, "no progress output");
  app.add_option("--shard", opt.shard, "K/N: only every N-th --scenario starting at the K-th; merge with `safeland eval merge DIR/compare.csv ...`")
      ->capture_default_str();
  app.add_flag("--resume", opt.resume, "continue the --out of an interrupted run of the same study: run only the scenarios its journal lacks");
  auto* merge_option = app.add_option("--merge-shards", opt.merge_inputs,
                                      "combine the compare.csv outputs of shards of one study (what `safeland eval merge` runs)")
                           ->check(CLI::ExistingFile)
                           ->excludes(pipeline_option);
  app.add_option("--csv", opt.merge_csv, "with --merge-shards: write the merged compare.csv here (and compare_frames.csv, compare.html beside it)")
      ->needs(merge_option);
  // One value per occurrence (allow_extra_args(false)): `--set a=1 pipeline.yaml` must not swallow the pipeline.
  try {
    app.parse(argc, argv);
    if (opt.merge_inputs.empty() && pipeline_option->count() == 0) throw CLI::RequiredError(pipeline_option->get_name());
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  std::string command_line = "safeland compare";
  for (int i = 1; i < argc; ++i) command_line += std::string(" ") + argv[i];

  if (!opt.merge_inputs.empty()) {
    try {
      return mergeShards(opt.merge_inputs, opt.merge_csv, command_line);
    } catch (const std::exception& e) {
      std::cerr << "compare --merge-shards: " << e.what() << "\n";
      return kExitConfig;
    }
  }
  CompareStudy compare_study;
  try {
    std::tie(compare_study.shard_index, compare_study.shard_count) = study::parseShard(opt.shard);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return kExitConfig;
  }
  if (compare_study.shard_count > 1 && opt.scenarios.empty()) {
    std::cerr << "--shard: the unit of a compare study is a --scenario; give the study's scenarios\n";
    return kExitConfig;
  }

  LoadOptions base;
  base.plugin_paths = opt.plugin_paths;
  base.allowed_plugin_paths = opt.allowed_plugin_paths;
  base.overrides = opt.sets;
  base.threads = opt.threads;
  std::vector<ConfigError> errors;
  std::unique_ptr<Pipeline> pipeline;
  try {
    pipeline = Pipeline::load(opt.pipeline_file, base, errors);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitRuntime;
  }
  if (!pipeline) return reportErrors(errors);

  // Find the source and the detectors; a zone filter is compared like a detector, on the zones it keeps.
  std::vector<std::string> sources, detectors;
  for (const auto& name : pipeline->stageNames()) {
    const StageKind kind = pipeline->stageKind(name);
    if (kind == StageKind::kSource) sources.push_back(name);
    if ((kind == StageKind::kDetector || kind == StageKind::kZoneFilter) &&
        (opt.only_detectors.empty() || std::find(opt.only_detectors.begin(), opt.only_detectors.end(), name) != opt.only_detectors.end()))
      detectors.push_back(name);
  }
  if (sources.size() != 1) {
    std::cerr << fmt::format("{}: compare needs exactly one source stage (found {})\n", opt.pipeline_file, sources.size());
    return kExitConfig;
  }
  for (const auto& wanted : opt.only_detectors)
    if (std::find(detectors.begin(), detectors.end(), wanted) == detectors.end()) {
      std::cerr << fmt::format("--detectors: no detector stage named '{}'\n", wanted);
      return kExitConfig;
    }
  if (detectors.empty()) {
    std::cerr << fmt::format("{}: no detector stage to compare\n", opt.pipeline_file);
    return kExitConfig;
  }
  const std::string source = sources.front();
  const std::string truth_stream = source + ".truth";

  compare_study.pipeline_file = opt.pipeline_file;
  compare_study.scenarios = opt.scenarios;
  compare_study.max_frames = opt.max_frames;
  compare_study.sets = opt.sets;
  compare_study.min_region_m2 = opt.min_region_m2;
  compare_study.threads = opt.threads;
  compare_study.title = opt.title;
  compare_study.source = fmt::format("{} ({})", source, pipeline->stageType(source));
  for (const auto& d : detectors) compare_study.detectors.push_back({d, pipeline->stageType(d), stageParams(opt.pipeline_file, d, opt.sets)});
  const nlohmann::json settings = compare_study.toJson();

  std::error_code ec;
  fs::create_directories(opt.out_dir, ec);
  if (ec) {
    std::cerr << fmt::format("cannot create {}: {}\n", opt.out_dir, ec.message());
    return kExitRuntime;
  }
  // The study's journal: one line per finished scenario, beside compare.csv; an existing output is
  // only continued (--resume, the same study and shard), never overwritten.
  const std::string csv_path = (fs::path(opt.out_dir) / "compare.csv").string();
  std::optional<study::Journal> journal;
  try {
    journal.emplace(csv_path, settings, opt.resume);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return kExitConfig;
  }
  const std::vector<std::string> units = compare_study.units();
  if (opt.resume && !journal->done().empty())
    std::cerr << fmt::format("compare: resuming {}: {} of the shard's {} scenarios done\n", csv_path, journal->done().size(),
                             compare_study.shardUnits().size());

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);

  TruthAnalysis truth_analysis;
  ZoneScorer scorer;
  FrameScore score;
  bool runtime_error = false;
  std::optional<std::pair<std::string, nlohmann::json>> unfinished;  // a scenario cut short: reported, not journaled

  for (const std::size_t position : compare_study.shardPositions()) {
    if (g_stop) break;
    const std::string& scenario_name = units[position];
    if (journal->has(scenario_name)) continue;
    const std::string scenario = opt.scenarios.empty() ? "" : opt.scenarios[position];
    if (!scenario.empty()) {
      LoadOptions o = base;
      o.overrides.push_back(source + ".scenario=" + scenario);
      errors.clear();
      pipeline.reset();
      pipeline = Pipeline::load(opt.pipeline_file, o, errors);
      if (!pipeline) return reportErrors(errors);
    }
    const fs::path sink_dir = scenario.empty() ? fs::path(opt.out_dir) : fs::path(opt.out_dir) / scenario_name;
    Status status = pipeline->openSinks(sink_dir.string());
    if (!status.isOk()) {
      std::cerr << status.message() << "\n";
      return kExitRuntime;
    }
    nlohmann::json frame_records = nlohmann::json::array();
    Sample sample;  // the scenario's own: the last frame with truth whose index in the scenario is 0 or a power of two
    long long frames = 0, frames_without_truth = 0;
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    std::string run_stop = "max frames reached";
    while (opt.max_frames < 0 || frames < opt.max_frames) {
      if (g_stop) {
        run_stop = "interrupted";
        break;
      }
      status = pipeline->processFrame();
      if (status.isEndOfStream()) {
        run_stop = "end of stream";
        break;
      }
      if (!status.isOk()) {
        run_stop = "error: " + status.message();
        runtime_error = true;
        break;
      }
      const FrameRecord& record = pipeline->lastRecord();
      const GroundTruth* truth = pipeline->stream<GroundTruth>(truth_stream);
      bool have_truth = false;
      if (truth) {
        const Status analysed = truth_analysis.analyse(*truth, opt.min_region_m2);
        have_truth = analysed.isOk();
      }
      if (!have_truth) ++frames_without_truth;
      const Frame* frame = pipeline->stream<Frame>(source + ".frame");
      const bool keep_sample = have_truth && frame && ((frames & (frames - 1)) == 0);  // 0, 1, 2, 4, 8, ...: ends in the second half
      if (keep_sample) {
        sample.valid = true;
        sample.index = frames;
        sample.sequence = record.sequence;
        sample.time_s = record.time_s;
        frame->image_bgr.copyTo(sample.image);
        truth->free_mask.copyTo(sample.free_mask);
        sample.zones.assign(detectors.size(), {});
      }
      nlohmann::json frame_record = nlohmann::json::array();
      for (std::size_t i = 0; i < detectors.size(); ++i) {
        double latency_ms = std::numeric_limits<double>::quiet_NaN();
        Status stage_status;
        for (const auto& t : record.timings)
          if (t.stage == detectors[i]) latency_ms = t.duration_ms, stage_status = t.status;
        const ZoneList* zones = pipeline->stream<ZoneList>(detectors[i] + ".zones");
        const bool failed = !stage_status.isOk();
        const FrameScore* scored = nullptr;
        if (zones && have_truth) {
          scorer.score(truth_analysis, *zones, score);
          scored = &score;
        }
        if (keep_sample && zones) sample.zones[i] = *zones;
        // The compare_frames.csv line after "scenario,frame," (the frame's index over the study is the renderer's).
        std::string row = fmt::format("{},{:.4f},{},{},{:.4f},", record.sequence, record.time_s, detectors[i], stage_status.codeName(), latency_ms);
        if (scored)
          row += fmt::format("{},{},{},{},{},{},{}", score.zones, score.zone_px, score.zone_free_px,
                             std::isfinite(score.precision()) ? fmt::format("{:.5f}", score.precision()) : "", score.regions,
                             score.regions_recalled, std::isfinite(score.recall()) ? fmt::format("{:.5f}", score.recall()) : "");
        else
          row += fmt::format("{},,,,,,", zones ? static_cast<long long>(zones->size()) : 0LL);
        frame_record.push_back(detectorFrameRecord(latency_ms, failed, scored, row));
      }
      frame_records.push_back(std::move(frame_record));
      ++frames;
      const auto now = std::chrono::steady_clock::now();
      if (!opt.quiet && now - last_print > std::chrono::seconds(5)) {
        last_print = now;
        std::cerr << fmt::format("{}frame {}{} | t = {:.1f} s | {:.1f} frames/s\n", scenario.empty() ? "" : scenario_name + ": ", frames,
                                 opt.max_frames > 0 ? fmt::format("/{}", opt.max_frames) : "", record.time_s,
                                 frames / std::chrono::duration<double>(now - start).count());
      }
    }
    RunSummary summary;
    summary.frames = frames;
    summary.interrupted = run_stop == "interrupted";
    summary.stop_reason = run_stop;
    summary.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const Status closed = pipeline->closeSinks(summary);
    if (!closed.isOk()) std::cerr << closed.message() << "\n";
    if (!opt.quiet)
      std::cerr << fmt::format("{}{} frames in {:.1f} s ({})\n", scenario.empty() ? "" : scenario_name + ": ", frames, summary.wall_time_s, run_stop);
    nlohmann::json unit_record = {{"frames", std::move(frame_records)}, {"without_truth", frames_without_truth}, {"stop", run_stop}};
    if (const std::string jpeg = renderSample(sample, detectors); !jpeg.empty())
      unit_record["sample"] = sampleRecord(sample.index, sample.sequence, sample.time_s, jpeg);
    if (runtime_error || run_stop == "interrupted") {
      unfinished.emplace(scenario_name, std::move(unit_record));
      if (runtime_error) std::cerr << run_stop << "\n";
      break;
    }
    journal->append(scenario_name, unit_record);  // at once: a killed run keeps every finished scenario
  }

  // Every scenario this output holds, in the study's order (an unfinished one last).
  std::vector<UnitRecord> records;
  for (const auto& unit : units)
    if (auto it = journal->done().find(unit); it != journal->done().end()) records.emplace_back(unit, &it->second);
  if (unfinished) records.emplace_back(unfinished->first, &unfinished->second);
  try {
    writeStudy(compare_study, settings, journal->done(), records, csv_path, command_line);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return kExitRuntime;
  }
  if (runtime_error) return kExitRuntime;
  return g_stop ? 130 : kExitOk;
}
