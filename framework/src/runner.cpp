#include <chrono>

#include <fmt/format.h>

#include "safeland/framework/pipeline.hpp"

namespace safeland {

RunSummary runPipeline(Pipeline& pipeline, const RunOptions& options) {
  RunSummary summary;
  const auto start = std::chrono::steady_clock::now();
  Status status = pipeline.openSinks(options.output_dir);
  if (!status.isOk()) {
    summary.stop_reason = "error: " + status.message();
    return summary;
  }
  std::vector<double> total_ms;
  std::string last_decision_state, last_decision_reason;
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
    if (!status.isOk()) {
      summary.stop_reason = "error: " + status.message();
      break;
    }
    ++summary.frames;
    const FrameRecord& record = pipeline.lastRecord();
    if (summary.stage_names.empty()) {
      for (const auto& t : record.timings) summary.stage_names.push_back(t.stage);
      total_ms.assign(record.timings.size(), 0.0);
      summary.stage_max_ms.assign(record.timings.size(), 0.0);
      summary.stage_failures.assign(record.timings.size(), 0);
    }
    for (std::size_t i = 0; i < record.timings.size() && i < total_ms.size(); ++i) {
      total_ms[i] += record.timings[i].duration_ms;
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
    if (options.on_frame) options.on_frame(record);
  }
  if (summary.stop_reason.empty()) summary.stop_reason = "max frames reached";
  if (summary.result_line.empty() && !last_decision_state.empty())
    summary.result_line = fmt::format("not landed: last state {} after {} frames ({})", last_decision_state,
                                      summary.frames, last_decision_reason);
  for (std::size_t i = 0; i < total_ms.size(); ++i)
    summary.stage_mean_ms.push_back(summary.frames > 0 ? total_ms[i] / summary.frames : 0.0);
  summary.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // Sinks are closed on every path so nothing already written is lost.
  const Status closed = pipeline.closeSinks(summary);
  if (!closed.isOk() && summary.stop_reason.rfind("error", 0) != 0) summary.stop_reason = "error: " + closed.message();
  return summary;
}

}  // namespace safeland
