#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include <fmt/format.h>

#include "safeland/framework/pipeline.hpp"

namespace safeland {

namespace {
// Nearest-rank percentile (p in 0..100) of a non-empty sample.
double percentile(std::vector<double> values, double p) {
  const std::size_t rank = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(values.size())));
  const std::size_t index = std::min(values.size() - 1, rank == 0 ? 0 : rank - 1);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index), values.end());
  return values[index];
}

double steadySeconds(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

// Stages that fail, reported to RunOptions::on_log without flooding it: the first failed frame at
// once, then a count every kFailureReportEveryFrames failed frames, and the recovery. A stage
// skipped because its input was invalid is not failing itself (its producer is reported).
class FailureReporter {
 public:
  explicit FailureReporter(std::function<void(const std::string&)> log) : log_(std::move(log)) {}

  void frame(const FrameRecord& record) {
    if (!log_) return;
    if (streaks_.size() < record.timings.size()) streaks_.resize(record.timings.size());
    for (std::size_t i = 0; i < record.timings.size(); ++i) {
      const StageTiming& t = record.timings[i];
      Streak& s = streaks_[i];
      if (t.status.isOk()) {
        if (s.failed > 0)
          log_(fmt::format("stage '{}' works again on frame {}, after {} failed frame{} from frame {}", t.stage, record.sequence,
                           s.failed, s.failed == 1 ? "" : "s", s.first_sequence));
        s = Streak{};
        continue;
      }
      if (t.status.message().rfind("skipped: ", 0) == 0) continue;
      if (s.failed++ == 0) {
        s.first_sequence = record.sequence;
        log_(fmt::format("stage '{}' failed on frame {}: {}", t.stage, record.sequence, t.status.message()));
        continue;
      }
      s.last_message = t.status.message();
      if (++s.unreported >= kFailureReportEveryFrames) {
        log_(fmt::format("stage '{}' failed {} more frames, {} since frame {}, the last on frame {}: {}", t.stage, s.unreported,
                         s.failed, s.first_sequence, record.sequence, s.last_message));
        s.unreported = 0;
      }
    }
    last_sequence_ = record.sequence;
  }

  void end(const std::vector<std::string>& stage_names) {
    if (!log_) return;
    for (std::size_t i = 0; i < streaks_.size() && i < stage_names.size(); ++i)
      if (streaks_[i].unreported > 0)
        log_(fmt::format("stage '{}' failed {} more frames up to the end of the run (frame {}), {} since frame {}: {}",
                         stage_names[i], streaks_[i].unreported, last_sequence_, streaks_[i].failed,
                         streaks_[i].first_sequence, streaks_[i].last_message));
  }

 private:
  struct Streak {
    long long failed = 0;      ///< failed frames since the last frame it worked
    long long unreported = 0;  ///< of those, not yet in a report
    std::int64_t first_sequence = 0;
    std::string last_message;
  };
  std::function<void(const std::string&)> log_;
  std::vector<Streak> streaks_;
  std::int64_t last_sequence_ = 0;
};
}  // namespace

RunSummary runPipeline(Pipeline& pipeline, const RunOptions& options) {
  RunSummary summary;
  const auto start = std::chrono::steady_clock::now();
  Status status = pipeline.openSinks(options.output_dir);
  if (!status.isOk()) {
    summary.stop_reason = "error: " + status.message();
    return summary;
  }
  summary.threads = pipeline.threads();
  std::vector<double> total_ms, total_cpu_ms;
  std::vector<double> latency_ms, processing_ms;  // frames with a capture time only
  std::string last_decision_state, last_decision_reason;
  FailureReporter failures(options.on_log);
  // "No frame yet" from a live source: since when (the start of the run, or the last frame).
  auto waiting_since = std::chrono::steady_clock::now();
  const auto not_ready_sleep = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(std::max(0.0, options.not_ready_sleep_s)));
  while (options.max_frames < 0 || summary.frames < options.max_frames) {
    if (options.stop_requested && options.stop_requested->load()) {
      summary.interrupted = true;
      summary.stop_reason = "interrupted";
      break;
    }
    status = pipeline.processFrame();
    if (status.isEndOfStream()) {
      summary.stop_reason = "end of stream";
      break;
    }
    if (status.isNotReady()) {
      ++summary.source_not_ready;
      const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - waiting_since).count();
      summary.source_longest_wait_s = std::max(summary.source_longest_wait_s, waited_s);
      if (options.not_ready_limit_s > 0 && waited_s > options.not_ready_limit_s) {
        summary.stop_reason = fmt::format("error: the source has given no frame for {:.1f} s (limit {:g} s): {}", waited_s,
                                          options.not_ready_limit_s, status.message());
        break;
      }
      std::this_thread::sleep_for(not_ready_sleep);
      continue;
    }
    if (!status.isOk()) {
      summary.stop_reason = "error: " + status.message();
      break;
    }
    const auto processed = std::chrono::steady_clock::now();
    waiting_since = processed;
    ++summary.frames;
    const FrameRecord& record = pipeline.lastRecord();
    if (std::isfinite(record.capture_steady_s)) {
      latency_ms.push_back((steadySeconds(processed) - record.capture_steady_s) * 1e3);
      double sum_ms = 0.0;  // the source's read is left out: a live source's read is mostly waiting for the frame
      for (const auto& t : record.timings)
        if (pipeline.stageKind(t.stage) != StageKind::kSource) sum_ms += t.duration_ms;
      processing_ms.push_back(sum_ms);
    }
    if (summary.stage_names.empty()) {
      for (const auto& t : record.timings) summary.stage_names.push_back(t.stage);
      total_ms.assign(record.timings.size(), 0.0);
      total_cpu_ms.assign(record.timings.size(), 0.0);
      summary.stage_max_ms.assign(record.timings.size(), 0.0);
      summary.stage_failures.assign(record.timings.size(), 0);
    }
    for (std::size_t i = 0; i < record.timings.size() && i < total_ms.size(); ++i) {
      total_ms[i] += record.timings[i].duration_ms;
      total_cpu_ms[i] += record.timings[i].cpu_ms;
      summary.stage_max_ms[i] = std::max(summary.stage_max_ms[i], record.timings[i].duration_ms);
      if (!record.timings[i].status.isOk()) ++summary.stage_failures[i];
    }
    for (const auto& view : record.streams) {
      if (view.type != StreamType::kDecision || !view.valid) continue;
      const Decision& d = view.as<Decision>();
      last_decision_state = toString(d.state);
      last_decision_reason = d.reason;
      if (d.state == MissionState::kLanded || d.state == MissionState::kAbort) summary.result_line = d.reason;
    }
    failures.frame(record);
    if (options.on_frame) options.on_frame(record);
  }
  failures.end(summary.stage_names);
  if (summary.stop_reason.empty()) summary.stop_reason = "max frames reached";
  if (summary.result_line.empty() && !last_decision_state.empty())
    summary.result_line = fmt::format("not landed: last state {} after {} frames ({})", last_decision_state,
                                      summary.frames, last_decision_reason);
  for (std::size_t i = 0; i < total_ms.size(); ++i) {
    summary.stage_mean_ms.push_back(summary.frames > 0 ? total_ms[i] / summary.frames : 0.0);
    summary.stage_mean_cpu_ms.push_back(summary.frames > 0 ? total_cpu_ms[i] / summary.frames : 0.0);
  }
  if (!latency_ms.empty()) {
    summary.latency_frames = static_cast<std::int64_t>(latency_ms.size());
    summary.capture_to_send_p50_ms = percentile(latency_ms, 50);
    summary.capture_to_send_p99_ms = percentile(latency_ms, 99);
    summary.capture_to_send_max_ms = *std::max_element(latency_ms.begin(), latency_ms.end());
    summary.processing_p99_ms = percentile(processing_ms, 99);
  }
  summary.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // Sinks are closed on every path so nothing already written is lost.
  const Status closed = pipeline.closeSinks(summary);
  if (!closed.isOk() && summary.stop_reason.rfind("error", 0) != 0) summary.stop_reason = "error: " + closed.message();
  return summary;
}

}  // namespace safeland
