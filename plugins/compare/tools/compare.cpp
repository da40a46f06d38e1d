// `safeland compare PIPELINE.yaml`: runs every detector stage of a pipeline on exactly the same frames
// (one source; each frame goes through all detectors) and scores them against the source's ground
// truth. Writes compare.csv (one row per detector), compare_frames.csv (per frame and detector) and
// compare.html (self-contained report with inline SVG plots). See docs/compare.md.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/exit_codes.hpp>
#include <safeland/framework/pipeline.hpp>

#include "compare_metrics.hpp"
#include "compare_report.hpp"

namespace fs = std::filesystem;
using namespace safeland;
using namespace safeland::compare;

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
  try {
    const YAML::Node root = YAML::LoadFile(pipeline_file);
    const YAML::Node params = root["stages"][stage]["params"];
    if (params && params.IsMap())
      for (const auto& kv : params) values[kv.first.as<std::string>()] = yamlInline(kv.second);
  } catch (const std::exception&) {
    // The pipeline loaded already, so this only loses the parameter column.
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

/// One frame kept for the report's picture: image, truth mask and every detector's zones.
struct Sample {
  bool valid = false;
  long long index = 0;
  std::int64_t sequence = 0;
  double time_s = 0.0;
  std::string scenario;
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
};

struct DetectorState {
  std::string name;
  DetectorAccumulator total;
  std::vector<double> recall_per_frame;
};

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{"safeland compare: run several detectors on the same frames and score them against ground truth"};
  app.add_option("pipeline", opt.pipeline_file, "pipeline YAML with one source (with ground truth) and several detector stages")->required();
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
  // One value per occurrence (allow_extra_args(false)): `--set a=1 pipeline.yaml` must not swallow the pipeline.
  CLI11_PARSE(app, argc, argv);

  std::string command_line = "safeland compare";
  for (int i = 1; i < argc; ++i) command_line += std::string(" ") + argv[i];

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

  std::error_code ec;
  fs::create_directories(opt.out_dir, ec);
  if (ec) {
    std::cerr << fmt::format("cannot create {}: {}\n", opt.out_dir, ec.message());
    return kExitRuntime;
  }
  std::ofstream frames_csv(fs::path(opt.out_dir) / "compare_frames.csv");
  frames_csv << "scenario,frame,sequence,time_s,detector,status,latency_ms,zones,zone_px,zone_free_px,precision,gt_regions,regions_recalled,recall\n";

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);

  std::vector<DetectorState> states(detectors.size());
  for (std::size_t i = 0; i < detectors.size(); ++i) states[i].name = detectors[i];
  std::vector<ScenarioRow> per_scenario;
  TruthAnalysis truth_analysis;
  ZoneScorer scorer;
  FrameScore score;
  Sample sample;
  long long total_frames = 0, frames_without_truth = 0;
  std::string stop_reason;
  bool runtime_error = false;

  const std::vector<std::string> runs = opt.scenarios.empty() ? std::vector<std::string>{""} : opt.scenarios;
  std::vector<std::string> used_names;
  for (const std::string& scenario : runs) {
    if (g_stop) break;
    // The file stem names the scenario's rows and sink folder; a repeated stem gets a suffix.
    std::string scenario_name = scenario.empty() ? "all" : fs::path(scenario).stem().string();
    for (int k = 2; std::find(used_names.begin(), used_names.end(), scenario_name) != used_names.end(); ++k)
      scenario_name = fs::path(scenario).stem().string() + "_" + std::to_string(k);
    used_names.push_back(scenario_name);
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
    std::vector<DetectorAccumulator> scenario_acc(detectors.size());
    long long frames = 0;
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
      const bool keep_sample = have_truth && frame && ((total_frames & (total_frames - 1)) == 0);  // 0, 1, 2, 4, 8, ...: ends in the second half
      if (keep_sample) {
        sample.valid = true;
        sample.index = total_frames;
        sample.sequence = record.sequence;
        sample.time_s = record.time_s;
        sample.scenario = scenario_name;
        frame->image_bgr.copyTo(sample.image);
        truth->free_mask.copyTo(sample.free_mask);
        sample.zones.assign(detectors.size(), {});
      }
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
        states[i].total.add(latency_ms, failed, scored);
        scenario_acc[i].add(latency_ms, failed, scored);
        states[i].recall_per_frame.push_back(scored ? score.recall() : kNaN);
        if (keep_sample && zones) sample.zones[i] = *zones;
        frames_csv << fmt::format("{},{},{},{:.4f},{},{},{:.4f},", scenario_name, total_frames, record.sequence, record.time_s, detectors[i],
                                  stage_status.codeName(), latency_ms);
        if (scored)
          frames_csv << fmt::format("{},{},{},{},{},{},{}\n", score.zones, score.zone_px, score.zone_free_px,
                                    std::isfinite(score.precision()) ? fmt::format("{:.5f}", score.precision()) : "", score.regions,
                                    score.regions_recalled, std::isfinite(score.recall()) ? fmt::format("{:.5f}", score.recall()) : "");
        else
          frames_csv << fmt::format("{},,,,,,\n", zones ? static_cast<long long>(zones->size()) : 0LL);
      }
      ++frames;
      ++total_frames;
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
    if (!scenario.empty())
      for (std::size_t i = 0; i < detectors.size(); ++i) per_scenario.push_back({scenario_name, detectors[i], scenario_acc[i].summary()});
    stop_reason = run_stop;
    if (runtime_error) {
      std::cerr << run_stop << "\n";
      break;
    }
  }
  frames_csv.close();

  ReportData report;
  report.title = opt.title;
  report.pipeline_file = opt.pipeline_file;
  report.command_line = command_line;
  report.generated_utc = utcNow();
  report.source = fmt::format("{} ({})", source, pipeline ? pipeline->stageType(source) : "");
  report.frames = total_frames;
  report.min_region_m2 = opt.min_region_m2;
  report.stop_reason = stop_reason + (frames_without_truth ? fmt::format("; {} frames without ground truth", frames_without_truth) : "");
  report.scenarios = opt.scenarios;
  report.per_scenario = per_scenario;
  for (std::size_t i = 0; i < detectors.size(); ++i) {
    DetectorReport d;
    d.name = detectors[i];
    d.plugin = pipeline ? pipeline->stageType(detectors[i]) : "";
    d.params = stageParams(opt.pipeline_file, detectors[i], opt.sets);
    d.summary = states[i].total.summary();
    d.latencies_ms = states[i].total.latenciesMs();
    d.diameters = states[i].total.diameters();
    d.recall_per_frame = states[i].recall_per_frame;
    report.detectors.push_back(std::move(d));
  }
  report.sample_jpeg_base64 = renderSample(sample, detectors);
  if (sample.valid)
    report.sample_caption = fmt::format("frame {} (sequence {}, t = {:.2f} s{}): ground-truth obstacles tinted red; zones drawn in each detector's colour",
                                        sample.index, sample.sequence, sample.time_s, opt.scenarios.empty() ? "" : ", scenario " + sample.scenario);

  const fs::path csv_path = fs::path(opt.out_dir) / "compare.csv";
  const fs::path html_path = fs::path(opt.out_dir) / "compare.html";
  std::ofstream(csv_path) << renderSummaryCsv(report);
  std::ofstream(html_path) << renderHtml(report);

  // A short table on stdout.
  std::cout << fmt::format("{:<16} {:>7} {:>6} {:>9} {:>7} {:>7} {:>9} {:>9} {:>10} {:>9}\n", "detector", "frames", "fail", "precision",
                           "clean", "recall", "diam.err%", "area.err%", "lat.med ms", "lat.p99");
  for (const auto& d : report.detectors) {
    const auto& x = d.summary;
    auto f = [](double v, int decimals) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, decimals) : std::string("n/a"); };
    std::cout << fmt::format("{:<16} {:>7} {:>6} {:>9} {:>7} {:>7} {:>9} {:>9} {:>10} {:>9}\n", d.name, x.frames, x.failures, f(x.precision, 3),
                             f(x.clean_zone_rate, 3), f(x.recall, 3), f(x.diameter_error_mean_pct, 1), f(x.area_error_mean_pct, 1),
                             f(x.latency_median_ms, 2), f(x.latency_p99_ms, 2));
  }
  std::cout << fmt::format("wrote {}, {}, {}\n", csv_path.string(), (fs::path(opt.out_dir) / "compare_frames.csv").string(), html_path.string());
  if (total_frames > 0 && frames_without_truth == total_frames)
    std::cerr << "warning: the source gave no ground truth: only latency is reported\n";
  if (runtime_error) return kExitRuntime;
  return g_stop ? 130 : kExitOk;
}
