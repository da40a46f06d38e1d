#pragma once
/// Stage interfaces: one per stage kind. A plugin implements one of them and describes itself with
/// a StageDescriptor (type id, ports, parameter schema).
///
/// Lifecycle, driven by the runner:
///   construct -> configure(params) -> per frame: read / filter / detect / track / evaluate / decide /
///   write -> (reset() between runs) -> destroy.
/// Threads: construction, configure, reset, sources, sinks and destruction run on the caller's
/// thread. With `threads:` > 1 the processing stages of one frame whose inputs are ready run at once
/// on a pool of threads, so a stage may be called from a different thread each frame; but a stage
/// instance is never called by two threads at once, and every stage still sees the frames in order
/// (frame n+1 starts only after frame n is complete). A stage must not keep thread_local state
/// across calls, and state shared between stage instances (statics) must be thread-safe.
///
/// Input lifetime: every input a stage receives (frames, zone lists, ...) is valid only during the
/// call. The buffers behind them are reused on the next frame; a `cv::Mat` copy shares its pixels,
/// so a stage that keeps an image across frames must keep a deep copy (`keepCopy`).
/// A stage reports failures by returning a Status; the runner also catches exceptions.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "safeland/params.hpp"
#include "safeland/status.hpp"
#include "safeland/types.hpp"

/// Interfaces are exported from the framework library so that their type info is unique across
/// plugins built with hidden visibility.
#define SAFELAND_API __attribute__((visibility("default")))

namespace safeland {

/// kFrameFilter: frame in, frame out (undistortion, depth from motion, resizing), before detectors.
/// kZoneFilter: zones (and the frame) in, zones out: vetoes or re-scores what a detector found.
enum class StageKind { kSource, kDetector, kTracker, kOccupancy, kDecision, kSink, kFrameFilter, kZoneFilter };
const char* toString(StageKind kind);  ///< "source", "detector", ..., "frame_filter", "zone_filter"
/// The <kind> segment of a type id "safeland.<kind>.<name>": toString(kind), except "filter" for
/// both filter kinds (safeland.filter.terrain is a zone filter, safeland.filter.motion_depth a frame filter).
const char* typeIdSegment(StageKind kind);

/// Types of the streams that connect stages.
enum class StreamType { kFrame, kGroundTruth, kZones, kTracks, kOccupancy, kDecision };
const char* toString(StreamType type);  ///< "frame", "ground_truth", "zones", ...

struct PortSpec {
  std::string name;
  StreamType type = StreamType::kFrame;
  bool optional = false;
  /// A delayed input receives the stream's value from the previous frame (a feedback edge, e.g.
  /// the decision fed back to a closed-loop simulator); it does not count for cycle detection.
  bool delayed = false;
  std::string doc;
};

/// The static description of a plugin type.
struct StageDescriptor {
  std::string type_id;  ///< "safeland.<kind>.<name>"
  StageKind kind = StageKind::kDetector;
  std::string summary;  ///< one line
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ParamSpec> params;

  /// A descriptor with the standard ports of `kind` (see docs/architecture.md).
  static StageDescriptor forKind(StageKind kind, std::string type_id, std::string summary,
                                 std::vector<ParamSpec> params);
};

/// Base of every stage. Out-of-line virtual destructor lives in the framework library.
class SAFELAND_API Stage {
 public:
  virtual ~Stage();
  /// Called once before the first frame with validated parameters (defaults filled in). Return an
  /// error for a value combination the schema cannot express.
  virtual Status configure(const Params& params) = 0;
  /// Forget all per-run state (tracks, background model, mission state).
  virtual void reset() {}
};

class SAFELAND_API SourceStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kSource;
  ~SourceStage() override;
  /// Produce the next frame (and ground truth when the source has it; leave truth.valid false
  /// otherwise). Return Status::endOfStream() when there are no more frames.
  virtual Status read(Frame& frame, GroundTruth& truth) = 0;
  /// Closed loop: the decision made on the previous frame (only called when `feedback` is wired).
  virtual void applyFeedback(const Decision& /*decision*/) {}
};

class SAFELAND_API FrameFilterStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kFrameFilter;
  ~FrameFilterStage() override;
  /// Write the filtered frame to `out`. `out` holds this stage's previous output (buffers to reuse);
  /// set every field, typically `out = in` (shares `in`'s pixels, no copy) and then replace what the
  /// filter changes with buffers of its own; never write into a buffer shared with `in`.
  virtual Status filter(const Frame& in, Frame& out) = 0;
};

class SAFELAND_API ZoneFilterStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kZoneFilter;
  ~ZoneFilterStage() override;
  /// Every zone of `in` ends in exactly one of `kept` (possibly with a lower score or a smaller
  /// radius, never a higher or larger one, best first) or `vetoed` (with `LandingZone::reason` set).
  /// `kept` and `vetoed` arrive cleared (capacity kept).
  virtual Status filter(const Frame& frame, const ZoneList& in, ZoneList& kept, ZoneList& vetoed) = 0;
};

class SAFELAND_API DetectorStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kDetector;
  ~DetectorStage() override;
  /// Landing zones found in `frame`, best first. `zones` arrives cleared (capacity kept).
  virtual Status detect(const Frame& frame, ZoneList& zones) = 0;
};

class SAFELAND_API TrackerStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kTracker;
  ~TrackerStage() override;
  /// Moving objects in `frame`. `tracks` arrives cleared (capacity kept).
  virtual Status track(const Frame& frame, TrackList& tracks) = 0;
};

class SAFELAND_API OccupancyStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kOccupancy;
  ~OccupancyStage() override;
  /// What lies below and around the drone. `zones` is null when not wired.
  virtual Status evaluate(const Frame& frame, const ZoneList* zones, OccupancyResult& result) = 0;
};

/// Inputs of a decision stage for one frame. A pointer is null when its port is not wired or when
/// its producer failed this frame; `input_fault` then says which input is missing and why.
struct DecisionInputs {
  const Frame* frame = nullptr;
  const ZoneList* zones = nullptr;
  const TrackList* tracks = nullptr;
  const OccupancyResult* occupancy = nullptr;
  std::string input_fault;  ///< empty when every wired input is valid
};

class SAFELAND_API DecisionStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kDecision;
  ~DecisionStage() override;
  /// Never a landing state when `inputs.input_fault` is set: the runner enforces this too.
  virtual Status decide(const DecisionInputs& inputs, Decision& decision) = 0;
};

/// Everything one frame produced, as seen by sinks.
struct StreamView {
  std::string name;  ///< "<stage>.<port>"
  StreamType type = StreamType::kFrame;
  bool valid = false;
  std::string error;          ///< why it is not valid
  const void* value = nullptr;  ///< points to the type given by `type` (Frame, ZoneList, ...)

  template <typename T>
  const T& as() const { return *static_cast<const T*>(value); }
};

struct StageTiming {
  std::string stage;
  double duration_ms = 0.0;  ///< wall time of the call (steady clock)
  Status status;
  /// CPU time the calling thread spent in the call (CLOCK_THREAD_CPUTIME_ID): unlike the wall time
  /// it does not grow when the stage waits for a core that another stage holds.
  double cpu_ms = 0.0;
};

struct FrameRecord {
  std::int64_t sequence = 0;
  double time_s = 0.0;
  /// The source frame's Frame::capture_steady_s (NaN unless a live source produced it).
  double capture_steady_s = std::numeric_limits<double>::quiet_NaN();
  std::vector<StreamView> streams;
  std::vector<StageTiming> timings;
};

/// Per-run facts given to sinks at open and close.
struct RunInfo {
  std::string pipeline_file;
  std::string output_dir;  ///< existing directory sinks write into
};

struct RunSummary {
  std::int64_t frames = 0;
  double wall_time_s = 0.0;
  bool interrupted = false;
  std::string stop_reason;
  std::vector<std::string> stage_names;
  std::vector<double> stage_mean_ms;      ///< wall time per frame
  std::vector<double> stage_max_ms;
  std::vector<double> stage_mean_cpu_ms;  ///< the calling thread's CPU time per frame
  int threads = 1;                        ///< threads the graph ran on (1: serial)
  std::vector<long long> stage_failures;
  std::string result_line;  ///< the mission's one-line result when a decision stage produced one
  /// Reads that returned Status::notReady ("no frame yet", live sources), and the longest run of
  /// them without a frame, in seconds.
  long long source_not_ready = 0;
  double source_longest_wait_s = 0.0;
  /// Capture-to-send latency over the frames with a capture time (Frame::capture_steady_s): from
  /// the capture to the return of the last sink's write (the MAVLink sink sends inside write), in
  /// ms; NaN when no frame had one. processing_p99_ms: p99 of the sum of the stage times per frame
  /// (source and sinks excluded: a live source's read is mostly waiting) over the same frames, for the latency target (p99 latency <= one frame period
  /// + p99 processing).
  std::int64_t latency_frames = 0;
  double capture_to_send_p50_ms = std::numeric_limits<double>::quiet_NaN();
  double capture_to_send_p99_ms = std::numeric_limits<double>::quiet_NaN();
  double capture_to_send_max_ms = std::numeric_limits<double>::quiet_NaN();
  double processing_p99_ms = std::numeric_limits<double>::quiet_NaN();
};

class SAFELAND_API SinkStage : public Stage {
 public:
  static constexpr StageKind kKind = StageKind::kSink;
  ~SinkStage() override;
  virtual Status open(const RunInfo& info) = 0;
  virtual Status write(const FrameRecord& record) = 0;
  /// Flush and close. Called also after an interruption or a runtime failure.
  virtual Status close(const RunSummary& summary) = 0;
};

}  // namespace safeland
