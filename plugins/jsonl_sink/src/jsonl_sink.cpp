// safeland.sink.jsonl: DIR/frames.jsonl (one JSON object per frame) and DIR/summary.json.
// The summary is written to a temporary file and renamed, so a reader sees the whole summary or
// none; a failed write is reported with its reason, never left as an empty file.
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <safeland/json.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;
namespace fs = std::filesystem;

struct JsonlConfig {
  std::string frames_file = "frames.jsonl", summary_file = "summary.json";
  long long flush_every = 30;
};

/// The parameters, one line each; the unit kOutputFileUnit marks a file the sink writes.
const ParamTable<JsonlConfig>& jsonlParams() {
  static const ParamTable<JsonlConfig> table = [] {
    ParamTable<JsonlConfig> t;
    t.add(&JsonlConfig::frames_file, "frames_file", kOutputFileUnit, "per-frame log, relative to the output directory");
    t.add(&JsonlConfig::summary_file, "summary_file", kOutputFileUnit, "run summary, relative to the output directory");
    t.add(&JsonlConfig::flush_every, "flush_every", "frames", "flush the log every N frames (1 = every frame)").atLeast(1);
    return t;
  }();
  return table;
}

class JsonlSink final : public SinkStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSink, "safeland.sink.jsonl", "writes frames.jsonl (every stream, every stage's time) and summary.json",
        jsonlParams().specs());
  }

  Status configure(const Params& params) override {
    c_ = jsonlParams().read(params);
    for (const auto& problem : {outputNameProblem("frames_file", c_.frames_file), outputNameProblem("summary_file", c_.summary_file)})
      if (!problem.empty()) return Status::error(problem);
    if (fs::path(c_.frames_file).lexically_normal() == fs::path(c_.summary_file).lexically_normal())
      return Status::error("frames_file and summary_file are the same file '" + c_.frames_file + "'");
    return Status::ok();
  }

  Status open(const RunInfo& info) override {
    dir_ = info.output_dir;
    pipeline_file_ = info.pipeline_file;
    frames_path_ = fs::path(dir_) / c_.frames_file;
    if (const std::string problem = symlinkProblem(frames_path_); !problem.empty()) return Status::error(problem);
    out_.open(frames_path_, std::ios::out | std::ios::trunc);
    if (!out_) return Status::error("cannot open " + frames_path_.string() + " for writing: " + std::strerror(errno));
    written_ = 0;
    return Status::ok();
  }

  Status write(const FrameRecord& record) override {
    out_ << toJson(record).dump() << '\n';
    if (++written_ % c_.flush_every == 0) out_.flush();
    return out_ ? Status::ok() : Status::error("write to " + frames_path_.string() + " failed: " + std::strerror(errno));
  }

  Status close(const RunSummary& summary) override {
    out_.flush();
    const bool frames_ok = static_cast<bool>(out_);
    out_.close();
    nlohmann::json j = toJson(summary);
    j["pipeline"] = pipeline_file_;
    j["frames_file"] = c_.frames_file;
    const std::string problem = writeFileWhole(fs::path(dir_) / c_.summary_file, j.dump(2) + "\n");
    if (!frames_ok) return Status::error("write to " + frames_path_.string() + " failed");
    return problem.empty() ? Status::ok() : Status::error(problem);
  }

 private:
  JsonlConfig c_;
  std::string dir_, pipeline_file_;
  fs::path frames_path_;
  long long written_ = 0;
  std::ofstream out_;
};

}  // namespace

SAFELAND_PLUGIN(JsonlSink)
