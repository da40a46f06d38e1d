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

class JsonlSink final : public SinkStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSink, "safeland.sink.jsonl", "writes frames.jsonl (every stream, every stage's time) and summary.json",
        {outputFileParam("frames_file", "frames.jsonl", "per-frame log, relative to the output directory"),
         outputFileParam("summary_file", "summary.json", "run summary, relative to the output directory"),
         ParamSpec::integer("flush_every", 30, "frames", "flush the log every N frames (1 = every frame)").atLeast(1)});
  }

  Status configure(const Params& params) override {
    frames_file_ = params.getString("frames_file");
    summary_file_ = params.getString("summary_file");
    flush_every_ = params.getInt("flush_every");
    for (const auto& problem : {outputNameProblem("frames_file", frames_file_), outputNameProblem("summary_file", summary_file_)})
      if (!problem.empty()) return Status::error(problem);
    if (fs::path(frames_file_).lexically_normal() == fs::path(summary_file_).lexically_normal())
      return Status::error("frames_file and summary_file are the same file '" + frames_file_ + "'");
    return Status::ok();
  }

  Status open(const RunInfo& info) override {
    dir_ = info.output_dir;
    pipeline_file_ = info.pipeline_file;
    frames_path_ = fs::path(dir_) / frames_file_;
    if (const std::string problem = symlinkProblem(frames_path_); !problem.empty()) return Status::error(problem);
    out_.open(frames_path_, std::ios::out | std::ios::trunc);
    if (!out_) return Status::error("cannot open " + frames_path_.string() + " for writing: " + std::strerror(errno));
    written_ = 0;
    return Status::ok();
  }

  Status write(const FrameRecord& record) override {
    out_ << toJson(record).dump() << '\n';
    if (++written_ % flush_every_ == 0) out_.flush();
    return out_ ? Status::ok() : Status::error("write to " + frames_path_.string() + " failed: " + std::strerror(errno));
  }

  Status close(const RunSummary& summary) override {
    out_.flush();
    const bool frames_ok = static_cast<bool>(out_);
    out_.close();
    nlohmann::json j = toJson(summary);
    j["pipeline"] = pipeline_file_;
    j["frames_file"] = frames_file_;
    const std::string problem = writeFileWhole(fs::path(dir_) / summary_file_, j.dump(2) + "\n");
    if (!frames_ok) return Status::error("write to " + frames_path_.string() + " failed");
    return problem.empty() ? Status::ok() : Status::error(problem);
  }

 private:
  std::string frames_file_, summary_file_, dir_, pipeline_file_;
  fs::path frames_path_;
  long long flush_every_ = 30;
  long long written_ = 0;
  std::ofstream out_;
};

}  // namespace

SAFELAND_PLUGIN(JsonlSink)
