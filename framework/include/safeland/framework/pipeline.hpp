#pragma once
/// Loading, validating and running a pipeline graph. Used by the `safeland` command and by tools
/// (evaluation commands, benchmarks) that run pipelines and read every stream of every frame.
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "safeland/framework/config_error.hpp"
#include "safeland/stage.hpp"

namespace safeland {

class PluginLoader;

struct LoadOptions {
  std::vector<std::string> plugin_paths;  ///< --plugin-path, searched first (trusted: the user gave them)
  /// --allow-plugin-path: folders a pipeline file's plugin_paths may name although they lie outside
  /// the pipeline file's own folder tree (an entry inside one of these, or equal to it, is allowed).
  std::vector<std::string> allowed_plugin_paths;
  std::vector<std::string> overrides;     ///< "stage.param=value", applied before validation
  /// false: validate the graph and parameters only. A stage that is not constructed is validated
  /// against the descriptor in its library's manifest, and its library is never opened.
  bool construct_stages = true;
  /// Construct only stages of these kinds (empty = all); others stay null (`safeland detect`).
  std::vector<StageKind> construct_only;
  /// Threads the graph runs on (--threads): 1 = serial, in execution order; N > 1 = processing
  /// stages whose inputs are ready run at once on N threads (the caller's and N-1 workers), with
  /// OpenCV's own parallel loops set to one thread meanwhile. 0 = the pipeline file's `threads:`,
  /// else the number of cores this process may use.
  int threads = 0;
  /// Stage watchdog (--watchdog on|off): each processing stage with a deadline (its `deadline_ms:`
  /// in the pipeline file, else defaultDeadlineMs of its kind) runs on a thread of its own, and a
  /// call that has not answered within the deadline makes the stage's outputs invalid for that
  /// frame (so the decision holds, naming the stage and its time); the late call's result is
  /// dropped and the stage is skipped until it returns (docs/reliability.md, "Stage watchdog").
  /// Off by default here, so that the evaluation tools, benchmarks and tests that load pipelines
  /// stay deterministic whatever the machine's load; `safeland run` turns it on.
  bool watchdog = false;
};

/// The most threads a graph may run on (`threads:`, --threads).
inline constexpr int kMaxGraphThreads = 64;
/// A stage's `deadline_ms:` may be from 1 ms to this (or `off`).
inline constexpr double kMaxDeadlineMs = 60000.0;
/// The watchdog's deadline for a processing stage of `kind` without `deadline_ms:` (0 for sources
/// and sinks, which are never watched): above the longest times measured for that kind on the
/// shared 2-core machine under load, so that it fires on a stuck stage and not on a slow frame.
double defaultDeadlineMs(StageKind kind);
/// Cores this process may run on (sched_getaffinity), at least 1.
int availableCores();

/// A validated pipeline with its stages constructed and configured, ready to run.
class Pipeline {
 public:
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Parse, validate and (with construct_stages) build the pipeline in `yaml_path`. Returns null
  /// and fills `errors` (all of them, each with file:line:col) when anything is wrong.
  static std::unique_ptr<Pipeline> load(const std::string& yaml_path, const LoadOptions& options,
                                        std::vector<ConfigError>& errors);
  /// Same for YAML text; `display_name` is used as the file name in errors and for relative paths.
  static std::unique_ptr<Pipeline> loadFromString(const std::string& yaml_text, const std::string& display_name,
                                                  const LoadOptions& options, std::vector<ConfigError>& errors);

  /// Run one frame through every stage in dependency order (sinks too, once openSinks was called). Returns
  /// endOfStream when the source is exhausted; a stage failure does not stop the frame. Returns the
  /// source's notReady ("no frame yet", live sources) without running any other stage or sink;
  /// lastRecord() is then not a frame (its streams are empty).
  Status processFrame();
  /// Run `frame` through every constructed stage as if the source had produced it; stages that were
  /// not constructed (LoadOptions::construct_only) leave their streams invalid. `safeland detect`
  /// uses it with frame filters, detectors and zone filters on one image. Sinks run only when open.
  Status processGivenFrame(const Frame& frame);
  /// What the last processFrame produced. Valid until the next call.
  const FrameRecord& lastRecord() const;
  /// Find a stream of the last record by name ("stage.port"); null when absent or invalid.
  template <typename T>
  const T* stream(const std::string& name) const {
    const StreamView* view = findStream(name);
    return view && view->valid ? &view->as<T>() : nullptr;
  }
  const StreamView* findStream(const std::string& name) const;

  /// Stage instance names in execution order, and their kinds and type ids.
  std::vector<std::string> stageNames() const;
  StageKind stageKind(const std::string& stage) const;
  const std::string& stageType(const std::string& stage) const;
  /// The constructed stage (null before construction); for tools that call one stage directly.
  Stage* stage(const std::string& name) const;
  /// Name of the stream wired to `port` of `stage` (empty when not wired).
  std::string inputStream(const std::string& stage, const std::string& port) const;
  /// Name of the stream `port` of `stage` produces (empty when it has no such output).
  std::string outputStream(const std::string& stage, const std::string& port) const;

  const std::string& file() const;
  const PluginLoader& loader() const;
  /// Threads the graph runs on (LoadOptions::threads resolved: at least 1; 1 when no two
  /// processing stages can ever run at once, e.g. a detector and the zone filter reading it).
  int threads() const;
  /// The deadline the watchdog applies to `stage` in milliseconds; 0 when it is not watched (the
  /// watchdog off, a source or sink, or `deadline_ms: off`).
  double deadlineMs(const std::string& stage) const;

  /// Open sinks (creating `output_dir`), then nothing else; called by run(). Takes the folder's
  /// run lock first (kOutputLockFile in safeland/output_paths.hpp, an exclusive flock held until closeSinks or destruction), so a
  /// second run into the same folder, in this process or another, is refused naming the folder and
  /// the process holding it.
  Status openSinks(const std::string& output_dir);
  Status closeSinks(const RunSummary& summary);
  void reset();

  struct Impl;

 private:
  explicit Pipeline(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct RunOptions {
  std::string output_dir = "out";
  long long max_frames = -1;                      ///< -1: until the source ends
  const std::atomic<bool>* stop_requested = nullptr;  ///< set by a signal handler to stop cleanly
  std::function<void(const FrameRecord&)> on_frame;   ///< called after each frame
  /// A source that says "no frame yet" (Status::notReady) is read again after `not_ready_sleep_s`;
  /// when it has produced no frame for longer than `not_ready_limit_s` the run stops with an error
  /// naming it (0 = wait for ever). A stop request is honoured between reads.
  double not_ready_sleep_s = 0.002;
  double not_ready_limit_s = 10.0;
  /// Where the runner reports stages that fail (an error, a thrown exception, a refused output, an
  /// input fault, the watchdog): the first failed frame of a stage at once, then once every
  /// kFailureReportEveryFrames failed frames while it keeps failing, and once when it works again;
  /// never once per frame. Null: not reported (frames.jsonl has every frame's status anyway).
  std::function<void(const std::string&)> on_log;
};

/// While a stage keeps failing, the runner reports it once per this many failed frames.
inline constexpr long long kFailureReportEveryFrames = 100;

/// Open sinks, process frames until the source ends, max_frames, or a stop request, then close
/// sinks (always, so outputs are flushed). Fills per-stage timing statistics.
RunSummary runPipeline(Pipeline& pipeline, const RunOptions& options);

/// The plugin search path, in order: --plugin-path entries, the YAML file's plugin_paths (already
/// absolute), $SAFELAND_PLUGIN_PATH (colon separated), then the install location next to the
/// framework library (<libdir>/safeland/plugins).
std::vector<std::string> pluginSearchPath(const std::vector<std::string>& command_line_paths,
                                          const std::vector<std::string>& yaml_paths);
/// The same folders, each with where it came from ("--plugin-path", "plugin_paths", "SAFELAND_PLUGIN_PATH",
/// "default"), for `safeland plugins` and messages.
struct PluginFolder {
  std::string path;
  std::string origin;
};
std::vector<PluginFolder> pluginSearchFolders(const std::vector<std::string>& command_line_paths,
                                              const std::vector<std::string>& yaml_paths);
std::string defaultPluginDirectory();

}  // namespace safeland
