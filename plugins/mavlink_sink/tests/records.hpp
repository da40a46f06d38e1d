#pragma once
// FrameRecords for the MAVLink sink tests: one frame stream and one decision stream, as the
// runner hands them to sinks.
#include <string>

#include <safeland/camera_model.hpp>
#include <safeland/stage.hpp>

namespace safeland::mavlink_sink::testing {

struct Step {
  Frame frame;
  Decision decision;
  bool decision_valid = true;
  std::string decision_error;
  FrameRecord record;

  // The record points into this Step: keep it alive (and unmoved) while the record is used.
  const FrameRecord& build(std::int64_t sequence, double time_s) {
    frame.sequence = sequence;
    frame.time_s = time_s;
    record = {};
    record.sequence = sequence;
    record.time_s = time_s;
    StreamView f;
    f.name = "camera.frame";
    f.type = StreamType::kFrame;
    f.valid = true;
    f.value = &frame;
    StreamView d;
    d.name = "mission.decision";
    d.type = StreamType::kDecision;
    d.valid = decision_valid;
    d.error = decision_error;
    d.value = decision_valid ? &decision : nullptr;
    record.streams = {f, d};
    return record;
  }
};

/// A frame 20 m above the ground (range finder), 640x480, fx = fy = 500.
inline Frame cameraFrame() {
  Frame f;
  f.intrinsics = makeIntrinsics(640, 480, 500.0);
  f.rangefinder_altitude_m = 20.0;
  f.vehicle.valid = true;
  f.vehicle.position_m = {10.0, 5.0, 20.0};
  return f;
}

}  // namespace safeland::mavlink_sink::testing
