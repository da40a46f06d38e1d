// Execution of a validated pipeline: one call per stage per frame in dependency order, each timed,
// plugin exceptions turned into statuses, and fail-safe decisions when inputs are missing. With
// threads > 1 the processing stages of a frame run on a small pool as soon as their inputs are ready.
#include "safeland/framework/pipeline.hpp"
#include "safeland/input_files.hpp"

#include <fcntl.h>
#include <sched.h>
#include <sys/file.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>
#include <variant>

#include <boost/dll/runtime_symbol_info.hpp>
#include <fmt/format.h>
#include <opencv2/core/utility.hpp>

#include "pipeline_graph.hpp"
#include "safeland/input_checks.hpp"
#include "safeland/output_paths.hpp"

namespace safeland {

namespace fs = std::filesystem;

std::string defaultPluginDirectory() {
  // <prefix>/lib/libsafeland_framework.so -> <prefix>/lib/safeland/plugins (build tree alike).
  const fs::path library = boost::dll::this_line_location();
  return (library.parent_path() / "safeland" / "plugins").string();
}

int availableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

using StreamValue = std::variant<Frame, GroundTruth, ZoneList, TrackList, OccupancyResult, Decision>;

namespace {

// CPU time of the calling thread: a stage's own work, whatever else runs on the machine.
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

// Thread policy: while any parallel pipeline's pool exists, OpenCV's own parallel loops run on one
// thread, so N graph threads use N cores and not N times OpenCV's pool (cv::setNumThreads is
// process-wide in OpenCV 4.6, so it cannot be set per worker). The last pool to go restores it.
std::mutex g_opencv_threads_mutex;
int g_parallel_pools = 0;
int g_saved_opencv_threads = 1;

void enterParallelPool() {
  std::lock_guard<std::mutex> lock(g_opencv_threads_mutex);
  if (g_parallel_pools++ > 0) return;
  g_saved_opencv_threads = cv::getNumThreads();
  if (g_saved_opencv_threads != 1) cv::setNumThreads(1);
}

void leaveParallelPool() {
  std::lock_guard<std::mutex> lock(g_opencv_threads_mutex);
  if (--g_parallel_pools > 0) return;
  if (g_saved_opencv_threads != 1) cv::setNumThreads(g_saved_opencv_threads);
}

StreamValue makeValue(StreamType type) {
  switch (type) {
    case StreamType::kFrame: return Frame{};
    case StreamType::kGroundTruth: return GroundTruth{};
    case StreamType::kZones: return ZoneList{};
    case StreamType::kTracks: return TrackList{};
    case StreamType::kOccupancy: return OccupancyResult{};
    case StreamType::kDecision: return Decision{};
  }
  return Frame{};
}

const void* valuePointer(const StreamValue& value) {
  return std::visit([](const auto& v) -> const void* { return &v; }, value);
}

// Clear an output before its producer runs, keeping buffers (vector capacity, image memory).
void clearForReuse(StreamValue& value) {
  std::visit(
      [](auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, ZoneList> || std::is_same_v<T, TrackList>) {
          v.clear();
        } else if constexpr (std::is_same_v<T, OccupancyResult>) {
          auto cells = std::move(v.cells);
          cells.clear();
          v = OccupancyResult{};
          v.cells = std::move(cells);
        } else if constexpr (std::is_same_v<T, GroundTruth>) {
          cv::Mat mask = v.free_mask;
          auto objects = std::move(v.objects);
          auto obstacles = std::move(v.obstacles);
          objects.clear();
          obstacles.clear();
          v = GroundTruth{};
          v.free_mask = mask;
          v.objects = std::move(objects);
          v.obstacles = std::move(obstacles);
        } else if constexpr (std::is_same_v<T, Decision>) {
          v = Decision{};
        } else {  // Frame: sources own their buffers; reset the optional parts
          v.rangefinder_altitude_m.reset();
          v.vehicle = VehicleState{};
        }
      },
      value);
}

// One run per output folder: an exclusive flock(2) on <dir>/kOutputLockFile while the sinks are
// open. flock rather than fcntl locks because flock locks belong to the open file, so two pipelines
// of one process (an evaluation tool) conflict too; the kernel drops the lock when the process
// dies, so a killed run leaves no stale lock behind. The holder writes its process id into the
// file for the refusal message; only that number is read back, never printed as text.
class OutputLock {
 public:
  OutputLock() = default;
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  ~OutputLock() { release(); }

  Status acquire(const fs::path& dir, const std::string& pipeline_file) {
    release();
    const fs::path path = dir / kOutputLockFile;
    // O_NOFOLLOW: a symbolic link planted at the lock's name is refused, not followed.
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0)
      return Status::error(fmt::format("cannot create the run lock {} of output directory {}: {}", path.string(),
                                       dir.string(), std::strerror(errno)));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      std::string holder = "another safeland run";
      char buffer[64] = {};
      const ssize_t n = ::pread(fd, buffer, sizeof buffer - 1, 0);
      long long pid = 0;
      if (n > 0 && std::sscanf(buffer, "pid %lld", &pid) == 1 && pid > 0) holder = fmt::format("safeland process {}", pid);
      ::close(fd);
      if (err != EWOULDBLOCK)
        return Status::error(fmt::format("cannot lock output directory {}: {}", dir.string(), std::strerror(err)));
      return Status::error(fmt::format("output directory {} is in use by {} (lock {} held); two runs into one folder "
                                       "would overwrite each other's files: give another --out or wait for that run to end",
                                       dir.string(), holder, path.string()));
    }
    const std::string text = fmt::format("pid {}\npipeline {}\n", static_cast<long long>(::getpid()), pipeline_file);
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
      const int err = errno;
      ::close(fd);
      return Status::error(fmt::format("cannot write the run lock {}: {}", path.string(), std::strerror(err)));
    }
    fd_ = fd;
    return Status::ok();
  }
  // The file stays (removing it would race with a run that has just opened it); the lock goes.
  void release() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

struct Slot {
  std::string name;
  StreamType type;
  /// Shared so that a watched stage's late call can keep the value it reads or writes: the slot
  /// then takes a fresh value before its producer writes again (see `Watch`).
  std::shared_ptr<StreamValue> value;
  bool valid = false;
  std::string error;
  /// A deep copy of a Frame whose pixels someone else also holds, made once per frame for the
  /// watched stages that read it (`lend`); null when none was needed.
  std::shared_ptr<StreamValue> lent;
  std::uint64_t lent_frame = 0;
};

/// What one stage call reads and writes: null inputs are unwired or invalid this frame. Holding
/// the values (shared) keeps them alive for a call that outlives its frame.
struct CallArgs {
  std::vector<std::shared_ptr<StreamValue>> in;
  std::vector<std::shared_ptr<StreamValue>> out;
  std::string input_fault;
};

Status callStage(StageKind kind, Stage& stage, CallArgs& args);

/// A plugin exception becomes an error status naming the stage instance.
Status guardedCall(const std::string& name, const std::string& type_id, StageKind kind, Stage& stage, CallArgs& args) {
  try {
    return callStage(kind, stage, args);
  } catch (const std::exception& e) {
    return Status::error(fmt::format("stage '{}' ({}) threw: {}", name, type_id, e.what()));
  } catch (...) {
    return Status::error(fmt::format("stage '{}' ({}) threw a non-standard exception", name, type_id));
  }
}

double msBetween(std::chrono::steady_clock::time_point from, std::chrono::steady_clock::time_point to) {
  return std::chrono::duration<double, std::milli>(to - from).count();
}

/// The stage watchdog's thread for one watched stage, started on its first call. The stage's
/// calls run here while the runner waits at most the deadline. A late call runs on here, holding
/// its inputs and outputs (the slots take fresh values), its result is dropped when it returns,
/// and until then the runner skips the stage: a stage that cannot be interrupted is never called
/// twice at once. Everything the thread touches is owned here (shared with the thread), so a
/// call still running when the pipeline is destroyed can be left behind on a detached thread.
struct Watch {
  enum class State { kIdle, kQueued, kDone };  ///< kQueued: handed over and not yet returned
  std::string name, type_id;
  StageKind kind = StageKind::kDetector;
  std::shared_ptr<Stage> stage;
  double deadline_ms = 0.0;

  std::mutex mutex;
  std::condition_variable changed;
  std::thread thread;
  State state = State::kIdle;
  bool abandoned = false;  ///< the runner stopped waiting: the result is dropped when the call returns
  bool stop = false;
  CallArgs args;  ///< the watch thread's while kQueued
  std::int64_t frame_sequence = 0;
  std::chrono::steady_clock::time_point handed_over, returned;
  Status status;
  double duration_ms = 0.0, cpu_ms = 0.0;
};

void watchLoop(const std::shared_ptr<Watch>& w) {
  std::unique_lock<std::mutex> lock(w->mutex);
  for (;;) {
    w->changed.wait(lock, [&] { return w->stop || w->state == Watch::State::kQueued; });
    if (w->state != Watch::State::kQueued) return;  // stopping, nothing to run
    lock.unlock();
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start_ms = threadCpuMs();
    Status status = guardedCall(w->name, w->type_id, w->kind, *w->stage, w->args);
    const double cpu_ms = threadCpuMs() - cpu_start_ms;
    const auto end = std::chrono::steady_clock::now();
    lock.lock();
    w->status = std::move(status);
    w->duration_ms = msBetween(start, end);
    w->cpu_ms = cpu_ms;
    w->returned = end;
    if (w->abandoned) {  // nobody waits for it: drop the late result and the values it held
      w->args = CallArgs{};
      w->abandoned = false;
      w->state = Watch::State::kIdle;
    } else {
      w->state = Watch::State::kDone;
    }
    w->changed.notify_all();
  }
}

/// A Mat whose pixels another holder may write while a late call still reads them.
bool sharedPixels(const cv::Mat& m) {
  if (m.empty()) return false;
  return !m.u || CV_XADD(&m.u->refcount, 0) > 1;  // no u: user memory, owned elsewhere
}

struct Node {
  std::string name;
  std::string type_id;
  StageKind kind;
  std::shared_ptr<Stage> stage;
  std::shared_ptr<Watch> watch;  ///< null: not watched (the watchdog off, deadline_ms: off, source, sink)
  std::vector<int> inputs;   // slot per descriptor input port, -1 = not wired
  std::vector<bool> delayed;
  std::vector<std::string> input_names;
  std::vector<int> outputs;
};

}  // namespace

struct Pipeline::Impl {
  std::unique_ptr<PluginLoader> loader = std::make_unique<PluginLoader>();  // declared first: destroyed last
  detail::Graph graph;
  std::vector<Node> nodes;
  std::vector<Slot> slots;
  FrameRecord record;
  bool sinks_open = false;
  OutputLock output_lock;  ///< held while the sinks are open
  std::string not_runnable;  ///< why processFrame cannot run (set once at load; empty = runnable)
  int consecutive_source_failures = 0;

  // The schedule, fixed at load: which node writes which timing, and who waits for whom.
  int threads = 1;
  std::vector<int> timing_index;             ///< per node: its entry in record.timings (-1: sink)
  std::vector<int> processing;               ///< nodes that are neither source nor sink, in execution order
  std::vector<std::vector<int>> dependents;  ///< per node: processing nodes reading its outputs this frame
  std::vector<int> dependency_count;         ///< per node: distinct processing nodes it waits for

  // The pool (threads > 1), started on the first frame. One mutex guards the ready list and the
  // counters; a stage's outputs are published to its dependents by that mutex too.
  std::mutex mutex;
  std::condition_variable changed;
  std::vector<int> ready, remaining;
  std::size_t unfinished = 0;
  bool stopping = false;
  std::exception_ptr escaped;  ///< first exception a stage's bookkeeping let out (rethrown on the caller)
  std::vector<std::thread> workers;

  // The stage watchdog (LoadOptions::watchdog).
  std::mutex lend_mutex;          ///< guards Slot::lent
  std::uint64_t frame_counter = 0;  ///< frames run, for Slot::lent_frame

  ~Impl() {
    stopWorkers();
    stopWatches();
  }

  void buildSchedule();
  Status runFrame(const Frame* given);  ///< given = null: the source reads the frame
  /// Runs the source (or takes the given frame); false with `stop` set when the frame ends here.
  bool runSource(Node& node, StageTiming& timing, const Frame* given, Status& stop);
  void runProcessing(Node& node, StageTiming& timing);
  void runProcessingParallel();
  int takeReady();                 ///< under `mutex`: the ready node first in execution order
  void finished(int node);         ///< under `mutex`
  void execute(int node) noexcept;  ///< on any thread
  void workerLoop();
  void stopWorkers();
  Status runNode(Node& node, StageTiming& timing);
  std::string outputFault(Node& node);
  CallArgs bindArgs(const Node& node, std::string input_fault);
  std::shared_ptr<StreamValue> lend(int slot);
  Status callWatched(Node& node, CallArgs args, StageTiming& timing);
  void waitForWatches();  ///< until no late call runs (before reset)
  void stopWatches();
  /// A slot about to be written: a fresh value when a late call still holds the current one.
  void prepareForWrite(Slot& slot);
  void failSafeDecision(Node& node, const std::string& why);
  void rejectFaultyFrame(const Node& source, StageTiming& timing);
};

void Pipeline::Impl::buildSchedule() {
  timing_index.assign(nodes.size(), -1);
  dependents.assign(nodes.size(), {});
  dependency_count.assign(nodes.size(), 0);
  int next_timing = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Node& node = nodes[i];
    if (node.kind == StageKind::kSink) continue;
    timing_index[i] = next_timing++;
    if (node.kind == StageKind::kSource) continue;
    processing.push_back(static_cast<int>(i));
    std::vector<int> producers;
    for (std::size_t port = 0; port < node.inputs.size(); ++port) {
      if (node.inputs[port] < 0 || node.delayed[port]) continue;  // a delayed input is last frame's value
      const int producer = graph.streams[node.inputs[port]].producer;
      if (producer < 0 || nodes[producer].kind == StageKind::kSource) continue;  // the source runs first
      if (std::find(producers.begin(), producers.end(), producer) == producers.end()) producers.push_back(producer);
    }
    dependency_count[i] = static_cast<int>(producers.size());
    for (int producer : producers) dependents[producer].push_back(static_cast<int>(i));
  }
  // A graph whose processing stages form one chain (each reads the one before it: the only
  // topological order) never has two stages ready at once: it runs serially, OpenCV keeps its pool.
  bool chain = true;
  for (std::size_t k = 1; k < processing.size() && chain; ++k) {
    const auto& after = dependents[processing[k - 1]];
    chain = std::find(after.begin(), after.end(), processing[k]) != after.end();
  }
  if (chain) threads = 1;
}

Pipeline::Pipeline(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pipeline::~Pipeline() {
  if (impl_ && impl_->sinks_open) closeSinks(RunSummary{});
}

std::unique_ptr<Pipeline> Pipeline::load(const std::string& yaml_path, const LoadOptions& options,
                                         std::vector<ConfigError>& errors) {
  // A device (/dev/zero, /dev/urandom), a FIFO or a huge file is refused before anything is read.
  std::string text;
  if (Status s = readRegularFile(yaml_path, kMaxPipelineFileBytes, "", text); !s.isOk()) {
    errors.push_back({{yaml_path, 0, 0}, "cannot open pipeline file: " + s.message()});
    return nullptr;
  }
  return loadFromString(text, yaml_path, options, errors);
}

std::unique_ptr<Pipeline> Pipeline::loadFromString(const std::string& yaml_text, const std::string& display_name,
                                                   const LoadOptions& options, std::vector<ConfigError>& errors) {
  if (options.threads < 0 || options.threads > kMaxGraphThreads) {  // checked before anything is loaded
    errors.push_back({{display_name, 0, 0}, fmt::format("threads {}: must be from 1 (serial) to {}, or 0 for the pipeline's "
                                                        "threads: (else the number of cores)", options.threads, kMaxGraphThreads)});
    return nullptr;
  }
  auto impl = std::make_unique<Impl>();
  if (!detail::buildGraph(yaml_text, display_name, options, *impl->loader, impl->graph, errors)) return nullptr;

  for (const auto& st : impl->graph.streams) {
    Slot slot;
    slot.name = st.name;
    slot.type = st.type;
    slot.value = std::make_shared<StreamValue>(makeValue(st.type));
    impl->slots.push_back(std::move(slot));
  }
  const std::size_t errors_before = errors.size();
  for (const auto& g : impl->graph.stages) {
    Node node;
    node.name = g.name;
    node.type_id = g.type_id;
    node.kind = g.descriptor->kind;
    node.inputs = g.input_streams;
    for (const auto& port : g.descriptor->inputs) {
      node.delayed.push_back(port.delayed);
      node.input_names.push_back(port.name);
    }
    node.outputs = g.output_streams;
    if (detail::constructsStage(options, node.kind)) {
      try {
        node.stage = impl->loader->create(g.type_id);
        const Status status = node.stage->configure(g.params);
        if (!status.isOk())
          errors.push_back({g.where, fmt::format("stage '{}' ({}): configuration rejected: {}", g.name, g.type_id, status.message())});
      } catch (const std::exception& e) {
        errors.push_back({g.where, fmt::format("stage '{}' ({}): configuration threw: {}", g.name, g.type_id, e.what())});
      }
    }
    const bool processing = node.kind != StageKind::kSource && node.kind != StageKind::kSink;
    const double deadline_ms = g.deadline_ms >= 0.0 ? g.deadline_ms : defaultDeadlineMs(node.kind);
    if (options.watchdog && processing && deadline_ms > 0.0 && node.stage) {
      node.watch = std::make_shared<Watch>();
      node.watch->name = node.name;
      node.watch->type_id = node.type_id;
      node.watch->kind = node.kind;
      node.watch->stage = node.stage;
      node.watch->deadline_ms = deadline_ms;
    }
    impl->nodes.push_back(std::move(node));
  }
  if (errors.size() != errors_before) return nullptr;
  impl->threads = std::min(kMaxGraphThreads, options.threads > 0 ? options.threads
                                             : impl->graph.threads > 0 ? impl->graph.threads : availableCores());
  impl->buildSchedule();
  for (const Node& node : impl->nodes)
    if (!node.stage && impl->not_runnable.empty())
      impl->not_runnable = fmt::format("stage '{}' was not constructed (validate-only or partial load)", node.name);
  return std::unique_ptr<Pipeline>(new Pipeline(std::move(impl)));
}

// A frame no stage should look at (input_checks.hpp) is an input fault: every stage that reads it is
// skipped and the decision holds with the reason. A run goes on through such frames (a lens cap can
// come off again); ground truth stays valid for evaluation.
void Pipeline::Impl::rejectFaultyFrame(const Node& source, StageTiming& timing) {
  Slot& frame = slots[source.outputs[0]];
  const std::string fault = inputFault(std::get<Frame>(*frame.value));
  if (fault.empty()) return;
  frame.valid = false;
  frame.error = fmt::format("input fault in frame {} from '{}': {}", std::get<Frame>(*frame.value).sequence, source.name, fault);
  timing.status = Status::invalidInput(frame.error);
}

void Pipeline::Impl::failSafeDecision(Node& node, const std::string& why) {
  Slot& out = slots[node.outputs[0]];
  Decision decision;
  decision.state = MissionState::kHold;
  decision.reason = why;
  *out.value = decision;
  out.valid = true;
}

namespace {
Status callStage(StageKind kind, Stage& stage, CallArgs& args) {
  auto in = [&](std::size_t port) -> const StreamValue* { return args.in[port].get(); };
  auto out = [&](std::size_t port) -> StreamValue& { return *args.out[port]; };
  const std::string& input_fault = args.input_fault;
  switch (kind) {
    case StageKind::kSource:
      return static_cast<SourceStage&>(stage).read(std::get<Frame>(out(0)), std::get<GroundTruth>(out(1)));
    case StageKind::kFrameFilter:
      return static_cast<FrameFilterStage&>(stage).filter(std::get<Frame>(*in(0)), std::get<Frame>(out(0)));
    case StageKind::kDetector:
      return static_cast<DetectorStage&>(stage).detect(std::get<Frame>(*in(0)), std::get<ZoneList>(out(0)));
    case StageKind::kZoneFilter:
      return static_cast<ZoneFilterStage&>(stage)
          .filter(std::get<Frame>(*in(0)), std::get<ZoneList>(*in(1)), std::get<ZoneList>(out(0)),
                  std::get<ZoneList>(out(1)));
    case StageKind::kTracker:
      return static_cast<TrackerStage&>(stage).track(std::get<Frame>(*in(0)), std::get<TrackList>(out(0)));
    case StageKind::kOccupancy: {
      const StreamValue* zones = in(1);
      return static_cast<OccupancyStage&>(stage)
          .evaluate(std::get<Frame>(*in(0)), zones ? &std::get<ZoneList>(*zones) : nullptr,
                    std::get<OccupancyResult>(out(0)));
    }
    case StageKind::kDecision: {
      DecisionInputs inputs;
      if (const auto* v = in(0)) inputs.frame = &std::get<Frame>(*v);
      if (const auto* v = in(1)) inputs.zones = &std::get<ZoneList>(*v);
      if (const auto* v = in(2)) inputs.tracks = &std::get<TrackList>(*v);
      if (const auto* v = in(3)) inputs.occupancy = &std::get<OccupancyResult>(*v);
      inputs.input_fault = input_fault;
      Decision& decision = std::get<Decision>(out(0));
      const Status status = static_cast<DecisionStage&>(stage).decide(inputs, decision);
      // Never descend or report a landing on missing or invalid input, whatever the plugin said.
      if (status.isOk() && !input_fault.empty() && isLandingState(decision.state)) {
        decision.state = MissionState::kHold;
        decision.setpoint = Setpoint{};
        decision.reason = "hold (runner override): " + input_fault;
      }
      if (status.isOk() && decision.reason.empty()) decision.reason = "no reason given by the decision stage";
      return status;
    }
    case StageKind::kSink:
      break;
  }
  return Status::error("not a processing stage");
}
}  // namespace

// A stage's output must be usable as its type promises (input_checks.hpp): a zone, track or
// occupancy result that is NaN, infinite, outside the image, absurdly fast or inconsistent makes
// the stage's output invalid this frame (so the decision holds with the reason), instead of being
// passed on for every consumer to second-guess. A decision with an unusable setpoint is turned
// into a hold. Returns why an output is refused, empty when it is not.
std::string Pipeline::Impl::outputFault(Node& node) {
  auto frameSize = [&](std::size_t port, int& cols, int& rows) {
    cols = rows = 0;
    const int slot = node.inputs.size() > port ? node.inputs[port] : -1;
    if (slot < 0 || !slots[slot].valid) return;
    const Frame& frame = std::get<Frame>(*slots[slot].value);
    cols = frame.image_bgr.empty() ? frame.intrinsics.width_px : frame.image_bgr.cols;
    rows = frame.image_bgr.empty() ? frame.intrinsics.height_px : frame.image_bgr.rows;
  };
  auto out = [&](std::size_t port) -> StreamValue& { return *slots[node.outputs[port]].value; };
  int cols = 0, rows = 0;
  switch (node.kind) {
    case StageKind::kDetector:
      frameSize(0, cols, rows);
      return zonesFault(std::get<ZoneList>(out(0)), cols, rows);
    case StageKind::kZoneFilter: {
      frameSize(0, cols, rows);
      std::string fault = zonesFault(std::get<ZoneList>(out(0)), cols, rows);
      if (fault.empty()) fault = zonesFault(std::get<ZoneList>(out(1)), cols, rows);
      return fault;
    }
    case StageKind::kTracker: return tracksFault(std::get<TrackList>(out(0)));
    case StageKind::kOccupancy: return occupancyFault(std::get<OccupancyResult>(out(0)));
    case StageKind::kDecision: {
      Decision& decision = std::get<Decision>(out(0));
      if (const std::string fault = decisionFault(decision); !fault.empty()) {
        decision.state = MissionState::kHold;
        decision.setpoint = Setpoint{};
        decision.reason = "hold (runner override): decision not usable: " + fault + " (was: " + decision.reason + ")";
      }
      return {};
    }
    default: return {};
  }
}

double defaultDeadlineMs(StageKind kind) {
  // Per kind, above the longest wall times measured for that kind on the shared 2-core machine
  // (docs/reliability.md, "Stage watchdog": 412 ms for canny_plz, 419 ms for the motion tracker at
  // a load average of 11, for 5-8 ms of CPU each): a stage this late is stuck or starved of a core,
  // and a false alarm costs a held frame, never a landing.
  switch (kind) {
    case StageKind::kFrameFilter: return 2000.0;  // motion depth: up to 66 ms per keyframe
    case StageKind::kDetector: return 1000.0;
    case StageKind::kZoneFilter: return 1000.0;
    case StageKind::kTracker: return 1000.0;
    case StageKind::kOccupancy: return 1000.0;
    case StageKind::kDecision: return 500.0;
    case StageKind::kSource:
    case StageKind::kSink: return 0.0;
  }
  return 0.0;
}

void Pipeline::Impl::prepareForWrite(Slot& slot) {
  // Only a late call holds a slot's value besides the slot (use_count never rises behind our back:
  // copies are made on this thread or under the scheduler, before the producer runs).
  if (slot.value.use_count() > 1) slot.value = std::make_shared<StreamValue>(makeValue(slot.type));
  else clearForReuse(*slot.value);
}

// A watched stage's Frame input whose pixels someone else also holds (a source's own buffer, a
// frame filter's `out = in`) could be written by that holder while a late call still reads it, so
// such a frame is deep-copied for the watched stages, once per frame; a frame whose pixels only its
// slot holds is lent as it is (the slot takes a fresh value if a late call keeps it).
std::shared_ptr<StreamValue> Pipeline::Impl::lend(int index) {
  Slot& slot = slots[index];
  if (slot.type != StreamType::kFrame && slot.type != StreamType::kGroundTruth) return slot.value;
  std::lock_guard<std::mutex> lock(lend_mutex);
  if (slot.lent && slot.lent_frame == frame_counter) return slot.lent;
  if (slot.type == StreamType::kFrame) {
    const Frame& frame = std::get<Frame>(*slot.value);
    if (!sharedPixels(frame.image_bgr) && !sharedPixels(frame.depth_m)) return slot.value;
    slot.lent = std::make_shared<StreamValue>(keepCopy(frame));
  } else {
    GroundTruth copy = std::get<GroundTruth>(*slot.value);
    copy.free_mask = copy.free_mask.clone();
    slot.lent = std::make_shared<StreamValue>(std::move(copy));
  }
  slot.lent_frame = frame_counter;
  return slot.lent;
}

CallArgs Pipeline::Impl::bindArgs(const Node& node, std::string input_fault) {
  CallArgs args;
  args.input_fault = std::move(input_fault);
  args.in.reserve(node.inputs.size());
  for (int slot : node.inputs)
    args.in.push_back(slot < 0 || !slots[slot].valid ? nullptr : node.watch ? lend(slot) : slots[slot].value);
  args.out.reserve(node.outputs.size());
  for (int slot : node.outputs) args.out.push_back(slots[slot].value);
  return args;
}

// The watchdog: hand the call to the stage's own thread and wait at most its deadline. In time:
// the call's status and timings, as if it had run here. Late: the stage's outputs are refused this
// frame (the slots take fresh values: the late call still writes into the old ones), its result is
// dropped when it returns, and the stage is skipped until then. Lateness is the time from the hand
// over to the return, as stamped by the stage's thread, so a call that took longer than its
// deadline is late even when this thread was not scheduled in time to see it still running.
Status Pipeline::Impl::callWatched(Node& node, CallArgs args, StageTiming& timing) {
  const std::shared_ptr<Watch>& w = node.watch;
  std::unique_lock<std::mutex> lock(w->mutex);
  if (!w->thread.joinable()) w->thread = std::thread([w] { watchLoop(w); });
  const auto now = std::chrono::steady_clock::now();
  if (w->state == Watch::State::kQueued)
    return Status::error(fmt::format("stage '{}' ({}): watchdog: skipped, still running its late call of frame {} "
                                     "({:.0f} ms so far, deadline {:g} ms)",
                                     node.name, node.type_id, w->frame_sequence, msBetween(w->handed_over, now), w->deadline_ms));
  w->args = std::move(args);
  w->state = Watch::State::kQueued;
  w->abandoned = false;
  w->frame_sequence = record.sequence;
  w->handed_over = now;
  w->changed.notify_all();
  const auto deadline = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double, std::milli>(w->deadline_ms));
  w->changed.wait_until(lock, deadline, [&] { return w->state == Watch::State::kDone; });
  if (w->state == Watch::State::kDone) {
    w->state = Watch::State::kIdle;
    w->args = CallArgs{};
    timing.duration_ms = w->duration_ms;
    timing.cpu_ms = w->cpu_ms;
    const double answered_ms = msBetween(w->handed_over, w->returned);
    if (answered_ms <= w->deadline_ms) return std::move(w->status);
    return Status::error(fmt::format("stage '{}' ({}): watchdog: answered after {:.1f} ms, deadline {:g} ms; late result dropped",
                                     node.name, node.type_id, answered_ms, w->deadline_ms));
  }
  w->abandoned = true;
  const double waited_ms = msBetween(w->handed_over, std::chrono::steady_clock::now());
  timing.duration_ms = waited_ms;
  timing.cpu_ms = 0.0;  // the call's CPU time is not known until it returns
  for (int slot : node.outputs) slots[slot].value = std::make_shared<StreamValue>(makeValue(slots[slot].type));
  return Status::error(fmt::format("stage '{}' ({}): watchdog: no answer after {:.1f} ms, deadline {:g} ms; its late result "
                                   "will be dropped and the stage skipped until the call returns",
                                   node.name, node.type_id, waited_ms, w->deadline_ms));
}

void Pipeline::Impl::waitForWatches() {
  for (Node& node : nodes) {
    if (!node.watch) continue;
    std::unique_lock<std::mutex> lock(node.watch->mutex);
    node.watch->changed.wait(lock, [&] { return node.watch->state != Watch::State::kQueued; });
  }
}

// A late call still running when the pipeline goes is waited for up to kWatchShutdownWait; after
// that its thread is detached and left to finish (it owns the stage, its library stays mapped:
// RTLD_NODELETE), so that a stuck stage cannot keep the process from ending.
void Pipeline::Impl::stopWatches() {
  constexpr auto kWatchShutdownWait = std::chrono::seconds(10);
  for (Node& node : nodes) {
    const std::shared_ptr<Watch>& w = node.watch;
    if (!w) continue;
    std::unique_lock<std::mutex> lock(w->mutex);
    if (!w->thread.joinable()) continue;
    w->stop = true;
    w->changed.notify_all();
    const bool idle = w->changed.wait_for(lock, kWatchShutdownWait, [&] { return w->state != Watch::State::kQueued; });
    lock.unlock();
    if (idle) w->thread.join();
    else w->thread.detach();
  }
}

Status Pipeline::Impl::runNode(Node& node, StageTiming& timing) {
  timing.stage = node.name;
  timing.duration_ms = timing.cpu_ms = 0.0;  // a skipped stage took no time (not last frame's)
  for (int slot : node.outputs) {
    prepareForWrite(slots[slot]);
    slots[slot].valid = false;
    slots[slot].error.clear();
  }
  // Inputs that are wired but invalid this frame (their producer failed or was skipped).
  std::string input_fault;
  for (std::size_t i = 0; i < node.inputs.size(); ++i) {
    const int slot = node.inputs[i];
    if (slot < 0 || node.delayed[i] || slots[slot].valid) continue;
    if (!input_fault.empty()) input_fault += "; ";
    input_fault += fmt::format("input '{}' ({}) invalid: {}", node.input_names[i], slots[slot].name, slots[slot].error);
  }
  if (!input_fault.empty() && node.kind != StageKind::kDecision) {
    timing.status = Status::invalidInput("skipped: " + input_fault);
    for (int slot : node.outputs) slots[slot].error = timing.status.message();
    return timing.status;
  }
  Status status;
  if (node.watch) {
    status = callWatched(node, bindArgs(node, std::move(input_fault)), timing);
  } else {
    CallArgs args = bindArgs(node, std::move(input_fault));
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start_ms = threadCpuMs();
    status = guardedCall(node.name, node.type_id, node.kind, *node.stage, args);
    timing.duration_ms = msBetween(start, std::chrono::steady_clock::now());
    timing.cpu_ms = threadCpuMs() - cpu_start_ms;
  }
  if (status.isOk()) {
    if (const std::string fault = outputFault(node); !fault.empty())
      status = Status::error(fmt::format("stage '{}' ({}): output refused: {}", node.name, node.type_id, fault));
  }
  timing.status = status;
  if (status.isOk()) {
    for (int slot : node.outputs) slots[slot].valid = true;
    // A source without ground truth leaves truth.valid false: the stream is then invalid.
    if (node.kind == StageKind::kSource && !std::get<GroundTruth>(*slots[node.outputs[1]].value).valid) {
      slots[node.outputs[1]].valid = false;
      slots[node.outputs[1]].error = "source provides no ground truth";
    }
  } else if (!status.isEndOfStream()) {
    const std::string message = status.message().rfind("stage '", 0) == 0
                                    ? status.message()
                                    : fmt::format("stage '{}' ({}): {}", node.name, node.type_id, status.message());
    for (int slot : node.outputs) slots[slot].error = message;
    if (node.kind == StageKind::kDecision) failSafeDecision(node, "hold: decision stage failed: " + message);
  }
  return status;
}

Status Pipeline::processFrame() {
  if (!impl_->not_runnable.empty()) return Status::error(impl_->not_runnable);
  return impl_->runFrame(nullptr);
}

Status Pipeline::processGivenFrame(const Frame& frame) { return impl_->runFrame(&frame); }

bool Pipeline::Impl::runSource(Node& node, StageTiming& timing, const Frame* given, Status& stop) {
  if (given) {
    for (Slot& slot : slots) slot.valid = false;
    timing = StageTiming{node.name, 0.0, Status::ok()};
    prepareForWrite(slots[node.outputs[0]]);
    *slots[node.outputs[0]].value = *given;
    slots[node.outputs[0]].valid = true;
    slots[node.outputs[1]].error = "no source ran: the frame was given";
    record.sequence = given->sequence;
    record.time_s = given->time_s;
    record.capture_steady_s = given->capture_steady_s;
    rejectFaultyFrame(node, timing);
    return true;
  }
  if (!node.stage) {  // a partial load (processGivenFrame): what this stage makes stays invalid
    timing = StageTiming{node.name, 0.0, Status::invalidInput("stage not constructed")};
    for (int slot : node.outputs) slots[slot].error = fmt::format("stage '{}' was not constructed", node.name);
    return true;
  }
  const int feedback = node.inputs.empty() ? -1 : node.inputs[0];
  if (feedback >= 0 && slots[feedback].valid) {
    try {
      static_cast<SourceStage&>(*node.stage).applyFeedback(std::get<Decision>(*slots[feedback].value));
    } catch (const std::exception& e) {
      stop = Status::error(fmt::format("stage '{}' ({}) threw on feedback: {}", node.name, node.type_id, e.what()));
      return false;
    }
  }
  for (Slot& slot : slots) slot.valid = false;  // a new frame: nothing downstream is valid yet
  const Status status = runNode(node, timing);
  // "No frame yet" (a live source): nothing else runs, no sink sees anything, no failure is
  // counted; the caller waits and asks again.
  if (status.isEndOfStream() || status.isNotReady()) {
    stop = status;
    return false;
  }
  if (!status.isOk()) {
    if (++consecutive_source_failures >= 10) {
      stop = Status::error(fmt::format("source '{}' failed 10 frames in a row: {}", node.name, status.message()));
      return false;
    }
  } else {
    consecutive_source_failures = 0;
    const Frame& frame = std::get<Frame>(*slots[node.outputs[0]].value);
    record.sequence = frame.sequence;
    record.time_s = frame.time_s;
    record.capture_steady_s = frame.capture_steady_s;
    rejectFaultyFrame(node, timing);
  }
  return true;
}

void Pipeline::Impl::runProcessing(Node& node, StageTiming& timing) {
  if (!node.stage) {  // a partial load (processGivenFrame): what this stage makes stays invalid
    timing = StageTiming{node.name, 0.0, Status::invalidInput("stage not constructed")};
    for (int slot : node.outputs) slots[slot].error = fmt::format("stage '{}' was not constructed", node.name);
    return;
  }
  runNode(node, timing);
}

int Pipeline::Impl::takeReady() {
  const auto first = std::min_element(ready.begin(), ready.end());
  const int node = *first;
  ready.erase(first);
  return node;
}

void Pipeline::Impl::finished(int node) {
  bool more = false;
  for (int d : dependents[node])
    if (--remaining[d] == 0) ready.push_back(d), more = true;
  if (--unfinished == 0 || more) changed.notify_all();
}

void Pipeline::Impl::execute(int node) noexcept {
  // runNode turns every plugin exception into a status; what may still escape (an allocation
  // failure in the bookkeeping) escapes processFrame on the caller's thread, as in serial runs.
  try {
    runProcessing(nodes[node], record.timings[timing_index[node]]);
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!escaped) escaped = std::current_exception();
  }
}

void Pipeline::Impl::workerLoop() {
  std::unique_lock<std::mutex> lock(mutex);
  for (;;) {
    changed.wait(lock, [&] { return stopping || !ready.empty(); });
    if (stopping) return;
    const int node = takeReady();
    lock.unlock();
    execute(node);
    lock.lock();
    finished(node);
  }
}

void Pipeline::Impl::stopWorkers() {
  if (workers.empty()) return;
  {
    std::lock_guard<std::mutex> lock(mutex);
    stopping = true;
  }
  changed.notify_all();
  for (auto& worker : workers) worker.join();
  workers.clear();
  leaveParallelPool();
}

// One frame's processing stages on the pool: the caller works too, and returns when every one has
// run. Frames never overlap, so each stage (the stateful decision included) sees frames in order.
void Pipeline::Impl::runProcessingParallel() {
  if (workers.empty()) {
    enterParallelPool();
    const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(threads) - 1, processing.size() - 1);
    for (std::size_t i = 0; i < count; ++i) workers.emplace_back([this] { workerLoop(); });
  }
  std::unique_lock<std::mutex> lock(mutex);
  remaining = dependency_count;
  ready.clear();
  for (int node : processing)
    if (remaining[node] == 0) ready.push_back(node);
  unfinished = processing.size();
  changed.notify_all();
  while (unfinished > 0) {
    if (ready.empty()) {
      changed.wait(lock, [&] { return unfinished == 0 || !ready.empty(); });
      continue;
    }
    const int node = takeReady();
    lock.unlock();
    execute(node);
    lock.lock();
    finished(node);
  }
  if (escaped) std::rethrow_exception(std::exchange(escaped, nullptr));
}

Status Pipeline::Impl::runFrame(const Frame* given) {
  ++frame_counter;
  record.streams.clear();
  record.timings.resize(nodes.size() - std::count_if(nodes.begin(), nodes.end(), [](const Node& n) { return n.kind == StageKind::kSink; }));
  for (std::size_t i = 0; i < nodes.size(); ++i) {  // the source comes first in execution order
    if (nodes[i].kind != StageKind::kSource) continue;
    Status stop;
    if (!runSource(nodes[i], record.timings[timing_index[i]], given, stop)) return stop;
  }
  if (threads > 1 && processing.size() > 1) {
    runProcessingParallel();
  } else {
    for (int node : processing) runProcessing(nodes[node], record.timings[timing_index[node]]);
  }
  {
    std::lock_guard<std::mutex> lock(lend_mutex);
    for (Slot& slot : slots) slot.lent.reset();  // a late call holds its own reference
  }
  for (const Slot& slot : slots)
    record.streams.push_back({slot.name, slot.type, slot.valid, slot.error, valuePointer(*slot.value)});
  for (Node& node : nodes) {
    if (node.kind != StageKind::kSink || !sinks_open) continue;
    Status status;
    try {
      status = static_cast<SinkStage&>(*node.stage).write(record);
    } catch (const std::exception& e) {
      status = Status::error(e.what());
    }
    if (!status.isOk()) return Status::error(fmt::format("sink '{}' ({}): {}", node.name, node.type_id, status.message()));
  }
  return Status::ok();
}

const FrameRecord& Pipeline::lastRecord() const { return impl_->record; }

const StreamView* Pipeline::findStream(const std::string& name) const {
  for (const auto& view : impl_->record.streams)
    if (view.name == name) return &view;
  return nullptr;
}

std::vector<std::string> Pipeline::stageNames() const {
  std::vector<std::string> names;
  for (const auto& node : impl_->nodes) names.push_back(node.name);
  return names;
}

namespace {
template <typename Nodes>
auto& findNode(Nodes& nodes, const std::string& name) {
  for (auto& node : nodes)
    if (node.name == name) return node;
  throw std::out_of_range("no stage named " + name);
}
}  // namespace

StageKind Pipeline::stageKind(const std::string& stage) const { return findNode(impl_->nodes, stage).kind; }
const std::string& Pipeline::stageType(const std::string& stage) const { return findNode(impl_->nodes, stage).type_id; }
Stage* Pipeline::stage(const std::string& name) const { return findNode(impl_->nodes, name).stage.get(); }

std::string Pipeline::inputStream(const std::string& stage, const std::string& port) const {
  const Node& node = findNode(impl_->nodes, stage);
  for (std::size_t i = 0; i < node.input_names.size(); ++i)
    if (node.input_names[i] == port && node.inputs[i] >= 0) return impl_->slots[node.inputs[i]].name;
  return {};
}

std::string Pipeline::outputStream(const std::string& stage, const std::string& port) const {
  const Node& node = findNode(impl_->nodes, stage);
  const auto& ports = impl_->loader->describe(node.type_id)->outputs;
  for (std::size_t i = 0; i < ports.size() && i < node.outputs.size(); ++i)
    if (ports[i].name == port) return impl_->slots[node.outputs[i]].name;
  return {};
}

const std::string& Pipeline::file() const { return impl_->graph.file; }
int Pipeline::threads() const { return impl_->threads; }
double Pipeline::deadlineMs(const std::string& stage) const {
  const Node& node = findNode(impl_->nodes, stage);
  return node.watch ? node.watch->deadline_ms : 0.0;
}
const PluginLoader& Pipeline::loader() const { return *impl_->loader; }

Status Pipeline::openSinks(const std::string& output_dir) {
  if (!impl_->not_runnable.empty()) return Status::error(impl_->not_runnable);  // nothing written
  std::error_code ec;
  fs::create_directories(output_dir, ec);
  if (ec) return Status::error(fmt::format("cannot create output directory {}: {}", output_dir, ec.message()));
  if (Status locked = impl_->output_lock.acquire(output_dir, impl_->graph.file); !locked.isOk()) return locked;
  const RunInfo info{impl_->graph.file, output_dir};
  for (Node& node : impl_->nodes) {
    if (node.kind != StageKind::kSink) continue;
    Status status;
    try {
      status = static_cast<SinkStage&>(*node.stage).open(info);
    } catch (const std::exception& e) {
      status = Status::error(e.what());
    }
    if (!status.isOk()) {
      impl_->output_lock.release();
      return Status::error(fmt::format("sink '{}' ({}): {}", node.name, node.type_id, status.message()));
    }
  }
  impl_->sinks_open = true;
  return Status::ok();
}

Status Pipeline::closeSinks(const RunSummary& summary) {
  if (!impl_->sinks_open) return Status::ok();
  impl_->sinks_open = false;
  Status result;
  for (Node& node : impl_->nodes) {
    if (node.kind != StageKind::kSink) continue;
    try {
      const Status status = static_cast<SinkStage&>(*node.stage).close(summary);
      if (!status.isOk() && result.isOk()) result = Status::error(fmt::format("sink '{}': {}", node.name, status.message()));
    } catch (const std::exception& e) {
      if (result.isOk()) result = Status::error(fmt::format("sink '{}' threw on close: {}", node.name, e.what()));
    }
  }
  impl_->output_lock.release();
  return result;
}

void Pipeline::reset() {
  impl_->waitForWatches();  // a stage must not be reset while a late call still runs in it
  for (Node& node : impl_->nodes)
    if (node.stage) node.stage->reset();
  for (Slot& slot : impl_->slots) slot.valid = false;
  impl_->consecutive_source_failures = 0;
}

}  // namespace safeland
