#include "safeland/json.hpp"

#include "safeland/camera_model.hpp"

#include <cmath>

#include <opencv2/core.hpp>

namespace safeland {

using nlohmann::json;

namespace {
// JSON has no NaN: unknown values are written as null.
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
}  // namespace

json toJson(const Vec2& v) { return {{"x", number(v.x)}, {"y", number(v.y)}}; }
json toJson(const Vec3& v) { return {{"x", number(v.x)}, {"y", number(v.y)}, {"z", number(v.z)}}; }

json toJson(const LandingZone& z) {
  json j = {{"id", z.id},
          {"cx_px", number(z.center_px.x)},
          {"cy_px", number(z.center_px.y)},
          {"radius_px", number(z.radius_px)},
          {"center_ground_m", toJson(z.center_ground_m)},
          {"diameter_m", number(z.diameter_m)},
          {"area_m2", number(z.area_m2)},
          {"score", number(z.score)}};
  if (!z.reason.empty()) j["reason"] = z.reason;
  return j;
}

json toJson(const Track& t) {
  return {{"id", t.id},
          {"box_px", {number(t.box_px.x_px), number(t.box_px.y_px), number(t.box_px.width_px), number(t.box_px.height_px)}},
          {"center_px", toJson(t.center_px)},
          {"center_ground_m", toJson(t.center_ground_m)},
          {"velocity_px_per_s", toJson(t.velocity_px_per_s)},
          {"velocity_mps", toJson(t.velocity_mps)},
          {"speed_mps", number(t.speed_mps)},
          {"velocity_sigma_mps", number(t.velocity_sigma_mps)},
          {"radius_m", number(t.radius_m)},
          {"age_frames", t.age_frames},
          {"confirmed", t.confirmed}};
}

json toJson(const OccupancyResult& o) {
  json cells = json::array();
  for (const auto& c : o.cells)
    cells.push_back({{"row", c.row},
                     {"col", c.col},
                     {"mean_depth_m", number(c.mean_depth_m)},
                     {"expected_depth_m", number(c.expected_depth_m)},
                     {"valid_pixels", c.valid_pixels},
                     {"invalid_pixels", c.invalid_pixels},
                     {"obstacle_fraction", number(c.obstacle_fraction)},
                     {"state", toString(c.state)}});
  return {{"valid", o.valid},
          {"rows", o.rows},
          {"cols", o.cols},
          {"cells", cells},
          {"freest_cell", o.freest_cell},
          {"steer_direction_ground", toJson(o.steer_direction_ground)},
          {"steer_magnitude", number(o.steer_magnitude)},
          {"below", toString(o.below)},
          {"rangefinder_disagreement_m", number(o.rangefinder_disagreement_m)},
          {"highest_obstacle_m", number(o.highest_obstacle_m)},
          {"reason", o.reason}};
}

json toJson(const Decision& d) {
  json out = {{"state", toString(d.state)},
              {"reason", d.reason},
              {"setpoint",
               {{"mode", toString(d.setpoint.mode)},
                {"position_m", toJson(d.setpoint.position_m)},
                {"velocity_mps", toJson(d.setpoint.velocity_mps)},
                {"yaw_rad", number(d.setpoint.yaw_rad)}}}};
  out["target"] = d.has_target ? toJson(d.target) : json(nullptr);
  return out;
}

json toJson(const GroundTruth& g) {
  json objects = json::array();
  for (const auto& o : g.objects)
    objects.push_back({{"id", o.id},
                       {"kind", o.kind},
                       {"position_m", toJson(o.position_m)},
                       {"velocity_mps", toJson(o.velocity_mps)},
                       {"center_px", toJson(o.center_px)},
                       {"velocity_px_per_s", toJson(o.velocity_px_per_s)},
                       {"box_px", {number(o.box_px.x_px), number(o.box_px.y_px), number(o.box_px.width_px), number(o.box_px.height_px)}},
                       {"radius_m", number(o.radius_m)},
                       {"moving", o.moving}});
  json obstacles = json::array();
  for (const auto& o : g.obstacles)
    obstacles.push_back({{"kind", o.kind},
                         {"center_m", toJson(o.center_m)},
                         {"size_m", toJson(o.size_m)},
                         {"yaw_rad", number(o.yaw_rad)},
                         {"height_m", number(o.height_m)}});
  return {{"height_m", number(g.height_m)},
          {"metres_per_px", number(g.metres_per_px)},
          {"free_fraction", g.free_mask.empty() ? json(nullptr) : json(cv::countNonZero(g.free_mask) / double(g.free_mask.total()))},
          {"objects", objects},
          {"obstacles", obstacles},
          {"touched_down", g.touched_down},
          {"touchdown_footprint_free", g.touchdown_footprint_free},
          {"nearest_object_m", number(g.nearest_object_m)}};
}

json toJson(const Frame& f) {
  json vehicle = nullptr;
  if (f.vehicle.valid)
    vehicle = {{"position_m", toJson(f.vehicle.position_m)},
               {"velocity_mps", toJson(f.vehicle.velocity_mps)},
               {"yaw_rad", number(f.vehicle.yaw_rad)}};
  json intrinsics = {{"fx_px", number(f.intrinsics.fx_px)},
                     {"fy_px", number(f.intrinsics.fy_px)},
                     {"cx_px", number(f.intrinsics.cx_px)},
                     {"cy_px", number(f.intrinsics.cy_px)}};
  // Only a lens model adds keys: pinhole logs stay byte-identical to those of safeland 0.4.
  if (f.intrinsics.isDistorted()) {
    intrinsics["distortion_model"] = toString(f.intrinsics.distortion);
    json c = json::array();
    const size_t n = f.intrinsics.distortion == DistortionModel::kFisheye ? 4 : 5;
    for (size_t i = 0; i < n; ++i) c.push_back(number(f.intrinsics.distortion_coeffs[i]));
    intrinsics["distortion_coeffs"] = c;
  }
  return {{"sequence", f.sequence},
          {"time_s", number(f.time_s)},
          {"width_px", f.image_bgr.cols},
          {"height_px", f.image_bgr.rows},
          {"has_depth", f.hasDepth()},
          {"rangefinder_altitude_m", f.rangefinder_altitude_m ? number(*f.rangefinder_altitude_m) : json(nullptr)},
          {"intrinsics", intrinsics},
          {"vehicle", vehicle}};
}

json toJson(const ZoneList& zones) {
  json out = json::array();
  for (const auto& z : zones) out.push_back(toJson(z));
  return out;
}

json toJson(const TrackList& tracks) {
  json out = json::array();
  for (const auto& t : tracks) out.push_back(toJson(t));
  return out;
}

json toJson(const StreamView& s) {
  if (!s.valid) return {{"valid", false}, {"error", s.error}};
  switch (s.type) {
    case StreamType::kFrame: return toJson(s.as<Frame>());
    case StreamType::kGroundTruth: return toJson(s.as<GroundTruth>());
    case StreamType::kZones: return toJson(s.as<ZoneList>());
    case StreamType::kTracks: return toJson(s.as<TrackList>());
    case StreamType::kOccupancy: return toJson(s.as<OccupancyResult>());
    case StreamType::kDecision: return toJson(s.as<Decision>());
  }
  return nullptr;
}

json toJson(const FrameRecord& r) {
  json streams = json::object();
  for (const auto& s : r.streams) streams[s.name] = {{"type", toString(s.type)}, {"valid", s.valid}, {"value", s.valid ? toJson(s) : json(nullptr)}, {"error", s.error}};
  json timings = json::object();
  for (const auto& t : r.timings) {
    json entry = {{"ms", t.duration_ms}, {"cpu_ms", t.cpu_ms}, {"status", t.status.codeName()}};
    if (!t.status.isOk()) entry["message"] = t.status.message();
    timings[t.stage] = entry;
  }
  return {{"sequence", r.sequence}, {"time_s", number(r.time_s)}, {"streams", streams}, {"stages", timings}};
}

json toJson(const RunSummary& s) {
  json stages = json::object();
  for (std::size_t i = 0; i < s.stage_names.size(); ++i)
    stages[s.stage_names[i]] = {{"mean_ms", i < s.stage_mean_ms.size() ? number(s.stage_mean_ms[i]) : json(nullptr)},
                                {"max_ms", i < s.stage_max_ms.size() ? number(s.stage_max_ms[i]) : json(nullptr)},
                                {"mean_cpu_ms", i < s.stage_mean_cpu_ms.size() ? number(s.stage_mean_cpu_ms[i]) : json(nullptr)},
                                {"failures", i < s.stage_failures.size() ? s.stage_failures[i] : 0}};
  json j = {{"frames", s.frames},
            {"wall_time_s", number(s.wall_time_s)},
            {"threads", s.threads},
            {"interrupted", s.interrupted},
            {"stop_reason", s.stop_reason},
            {"result", s.result_line},
            {"stages", stages}};
  // Only runs of a live source have these (recorded and simulated runs keep their summary).
  if (s.source_not_ready > 0)
    j["source_not_ready"] = {{"reads", s.source_not_ready}, {"longest_wait_s", number(s.source_longest_wait_s)}};
  if (s.latency_frames > 0)
    j["latency"] = {{"frames", s.latency_frames},
                    {"capture_to_send_p50_ms", number(s.capture_to_send_p50_ms)},
                    {"capture_to_send_p99_ms", number(s.capture_to_send_p99_ms)},
                    {"capture_to_send_max_ms", number(s.capture_to_send_max_ms)},
                    {"processing_p99_ms", number(s.processing_p99_ms)}};
  return j;
}

}  // namespace safeland
