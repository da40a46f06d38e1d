// safeland.sink.jsonl: DIR/frames.jsonl (one JSON object per frame) and DIR/summary.json.
#include <filesystem>
#include <fstream>

#include <safeland/json.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;

class JsonlSink final : public SinkStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSink, "safeland.sink.jsonl", "writes frames.jsonl (every stream, every stage's time) and summary.json",
        {ParamSpec::text("frames_file", "frames.jsonl", "per-frame log, relative to the output directory"),
         ParamSpec::text("summary_file", "summary.json", "run summary, relative to the output directory"),
         ParamSpec::integer("flush_every", 30, "frames", "flush the log every N frames (1 = every frame)").atLeast(1)});
  }

  Status configure(const Params& params) override {
    frames_file_ = params.getString("frames_file");
    summary_file_ = params.getString("summary_file");
    flush_every_ = params.getInt("flush_every");
    return Status::ok();
  }

  Status open(const RunInfo& info) override {
    dir_ = info.output_dir;
    pipeline_file_ = info.pipeline_file;
    const std::string path = (std::filesystem::path(dir_) / frames_file_).string();
    out_.open(path, std::ios::out | std::ios::trunc);
    if (!out_) return Status::error("cannot open " + path + " for writing");
    written_ = 0;
    return Status::ok();
  }

  Status write(const FrameRecord& record) override {
    out_ << toJson(record).dump() << '\n';
    if (++written_ % flush_every_ == 0) out_.flush();
    return out_ ? Status::ok() : Status::error("write to " + frames_file_ + " failed");
  }

  Status close(const RunSummary& summary) override {
    out_.flush();
    out_.close();
    nlohmann::json j = toJson(summary);
    j["pipeline"] = pipeline_file_;
    j["frames_file"] = frames_file_;
    const std::string path = (std::filesystem::path(dir_) / summary_file_).string();
    std::ofstream s(path, std::ios::out | std::ios::trunc);
    s << j.dump(2) << '\n';
    return s ? Status::ok() : Status::error("cannot write " + path);
  }

 private:
  std::string frames_file_, summary_file_, dir_, pipeline_file_;
  long long flush_every_ = 30;
  long long written_ = 0;
  std::ofstream out_;
};

}  // namespace

SAFELAND_PLUGIN(JsonlSink)
