// Out-of-line parts of the value types and stage interfaces: names, destructors, descriptors.
#include <cmath>

#include "safeland/camera_model.hpp"
#include "safeland/stage.hpp"

namespace safeland {

const char* Status::codeName() const {
  switch (code_) {
    case Code::kOk: return "ok";
    case Code::kEndOfStream: return "end_of_stream";
    case Code::kInvalidInput: return "invalid_input";
    case Code::kError: return "error";
    case Code::kNotReady: return "not_ready";
  }
  return "error";
}

std::string intrinsicsSizeMismatch(const CameraIntrinsics& intrinsics, int cols, int rows, const std::string& what) {
  if (intrinsics.width_px == cols && intrinsics.height_px == rows) return {};
  return what + " is " + std::to_string(cols) + "x" + std::to_string(rows) + " but the camera intrinsics are for " +
         std::to_string(intrinsics.width_px) + "x" + std::to_string(intrinsics.height_px);
}

const char* toString(MissionState state) {
  switch (state) {
    case MissionState::kSearch: return "search";
    case MissionState::kSelect: return "select";
    case MissionState::kApproach: return "approach";
    case MissionState::kWait: return "wait";
    case MissionState::kDescend: return "descend";
    case MissionState::kRelocate: return "relocate";
    case MissionState::kLanded: return "landed";
    case MissionState::kHold: return "hold";
    case MissionState::kClimb: return "climb";
    case MissionState::kAbort: return "abort";
  }
  return "hold";
}

const char* toString(CellState state) {
  switch (state) {
    case CellState::kFree: return "free";
    case CellState::kOccupied: return "occupied";
    case CellState::kUnknown: return "unknown";
  }
  return "unknown";
}

const char* toString(SetpointMode mode) {
  switch (mode) {
    case SetpointMode::kNone: return "none";
    case SetpointMode::kPosition: return "position";
    case SetpointMode::kVelocity: return "velocity";
  }
  return "none";
}

const char* toString(StageKind kind) {
  switch (kind) {
    case StageKind::kSource: return "source";
    case StageKind::kDetector: return "detector";
    case StageKind::kTracker: return "tracker";
    case StageKind::kOccupancy: return "occupancy";
    case StageKind::kDecision: return "decision";
    case StageKind::kSink: return "sink";
    case StageKind::kFrameFilter: return "frame_filter";
    case StageKind::kZoneFilter: return "zone_filter";
  }
  return "unknown";
}

const char* typeIdSegment(StageKind kind) {
  return kind == StageKind::kFrameFilter || kind == StageKind::kZoneFilter ? "filter" : toString(kind);
}

Frame keepCopy(const Frame& frame) {
  Frame copy = frame;
  copy.image_bgr = frame.image_bgr.clone();
  copy.depth_m = frame.depth_m.clone();
  return copy;
}

const char* toString(StreamType type) {
  switch (type) {
    case StreamType::kFrame: return "frame";
    case StreamType::kGroundTruth: return "ground_truth";
    case StreamType::kZones: return "zones";
    case StreamType::kTracks: return "tracks";
    case StreamType::kOccupancy: return "occupancy";
    case StreamType::kDecision: return "decision";
  }
  return "unknown";
}

Stage::~Stage() = default;
SourceStage::~SourceStage() = default;
DetectorStage::~DetectorStage() = default;
TrackerStage::~TrackerStage() = default;
OccupancyStage::~OccupancyStage() = default;
DecisionStage::~DecisionStage() = default;
SinkStage::~SinkStage() = default;
FrameFilterStage::~FrameFilterStage() = default;
ZoneFilterStage::~ZoneFilterStage() = default;

StageDescriptor StageDescriptor::forKind(StageKind kind, std::string type_id, std::string summary,
                                         std::vector<ParamSpec> params) {
  StageDescriptor d;
  d.type_id = std::move(type_id);
  d.kind = kind;
  d.summary = std::move(summary);
  d.params = std::move(params);
  const PortSpec frame_in{"frame", StreamType::kFrame, false, false, "camera frame"};
  switch (kind) {
    case StageKind::kSource:
      d.inputs = {{"feedback", StreamType::kDecision, true, true,
                   "previous frame's decision, for closed-loop sources"}};
      d.outputs = {{"frame", StreamType::kFrame, false, false, "camera frame with sensor data"},
                   {"truth", StreamType::kGroundTruth, false, false, "ground truth (invalid when unknown)"}};
      break;
    case StageKind::kDetector:
      d.inputs = {frame_in};
      d.outputs = {{"zones", StreamType::kZones, false, false, "landing zones, best first"}};
      break;
    case StageKind::kTracker:
      d.inputs = {frame_in};
      d.outputs = {{"tracks", StreamType::kTracks, false, false, "moving objects"}};
      break;
    case StageKind::kOccupancy:
      d.inputs = {frame_in, {"zones", StreamType::kZones, true, false, "zones to check (optional)"}};
      d.outputs = {{"occupancy", StreamType::kOccupancy, false, false, "occupancy and guidance"}};
      break;
    case StageKind::kDecision:
      d.inputs = {frame_in,
                  {"zones", StreamType::kZones, false, false, "candidate landing zones"},
                  {"tracks", StreamType::kTracks, true, false, "moving objects"},
                  {"occupancy", StreamType::kOccupancy, true, false, "occupancy below the drone"}};
      d.outputs = {{"decision", StreamType::kDecision, false, false, "mission state and setpoint"}};
      break;
    case StageKind::kSink:
      break;  // sinks see every stream of the frame
    case StageKind::kFrameFilter:
      d.inputs = {frame_in};
      d.outputs = {{"frame", StreamType::kFrame, false, false, "the filtered frame"}};
      break;
    case StageKind::kZoneFilter:
      d.inputs = {frame_in, {"zones", StreamType::kZones, false, false, "zones to filter"}};
      d.outputs = {{"zones", StreamType::kZones, false, false, "zones kept (lowered, never raised), best first"},
                   {"vetoed", StreamType::kZones, false, false, "zones vetoed, each with its reason"}};
      break;
  }
  return d;
}

}  // namespace safeland
