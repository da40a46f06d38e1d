#pragma once
/// Value types that flow between stages. Units are in the names (_m, _px, _s, _mps, _rad).
///
/// Frames of reference
/// - Image: pixel (u, v), u to the right, v down, origin at the top-left pixel's centre.
/// - Ground: a local level frame on the ground plane. x_m, y_m horizontal, and the vehicle's
///   altitude is its height above that plane (up positive). With yaw 0 the camera's image axes are
///   aligned with the ground axes (u grows with x, v grows with y); yaw rotates image axes into the
///   ground frame (see CameraModel).
///
/// These types carry no plugin code; plain structs with std:: and cv::Mat members only, so they are
/// safe on the plugin boundary (no fixed-size Eigen types, see docs/writing-a-plugin.md).
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace safeland {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

struct Vec3 {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
};

/// Axis-aligned box in pixels.
struct BoxPx {
  double x_px = 0.0;  ///< left
  double y_px = 0.0;  ///< top
  double width_px = 0.0;
  double height_px = 0.0;
};

/// Lens model of the camera (see docs/cameras.md).
enum class DistortionModel : int {
  kNone = 0,     ///< ideal pinhole (the default; exactly the maths of safeland <= 0.4)
  kRadTan = 1,   ///< OpenCV's radial-tangential model: coefficients k1, k2, p1, p2, k3
  kFisheye = 2,  ///< Kannala-Brandt as cv::fisheye: theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)
};

/// Intrinsics of the downward camera: pinhole matrix plus an optional lens distortion.
struct CameraIntrinsics {
  double fx_px = 0.0;
  double fy_px = 0.0;
  double cx_px = 0.0;
  double cy_px = 0.0;
  int width_px = 0;
  int height_px = 0;
  DistortionModel distortion = DistortionModel::kNone;
  /// kRadTan: k1, k2, p1, p2, k3 (OpenCV's order); kFisheye: k1, k2, k3, k4 and the 5th unused.
  std::array<double, 5> distortion_coeffs{};

  bool isValid() const {
    for (double c : distortion_coeffs)
      if (!std::isfinite(c)) return false;
    return fx_px > 0.0 && fy_px > 0.0 && width_px > 0 && height_px > 0 && std::isfinite(cx_px) &&
           std::isfinite(cy_px);
  }
  bool isDistorted() const { return distortion != DistortionModel::kNone; }
};

/// Vehicle state in the ground frame. position_m.z is the height above ground (up positive).
struct VehicleState {
  bool valid = false;
  Vec3 position_m;
  Vec3 velocity_mps;
  double yaw_rad = 0.0;
};

/// One camera frame and the sensor data that comes with it.
struct Frame {
  std::int64_t sequence = 0;
  double time_s = 0.0;
  cv::Mat image_bgr;  ///< CV_8UC3
  cv::Mat depth_m;    ///< optional: CV_32FC1 distance along the optical axis; NaN or 0 = invalid
  std::optional<double> rangefinder_altitude_m;  ///< empty when the range finder has no reading
  CameraIntrinsics intrinsics;
  VehicleState vehicle;
  /// Live sources: when the image was captured, in seconds of std::chrono::steady_clock (its
  /// time_since_epoch), the clock the MAVLink link stamps telemetry arrivals with; NaN for recorded
  /// and simulated frames. The runner measures capture-to-send latency from it.
  double capture_steady_s = std::numeric_limits<double>::quiet_NaN();

  bool hasDepth() const { return !depth_m.empty(); }
  /// Best height above ground: range finder if present, else vehicle state, else NaN.
  double altitudeM() const {
    if (rangefinder_altitude_m && std::isfinite(*rangefinder_altitude_m)) return *rangefinder_altitude_m;
    if (vehicle.valid && std::isfinite(vehicle.position_m.z)) return vehicle.position_m.z;
    return std::numeric_limits<double>::quiet_NaN();
  }
};

/// A deep copy of `frame` (its own image and depth buffers): what a stage keeps across frames,
/// since the frames it receives share buffers that are reused on the next frame.
Frame keepCopy(const Frame& frame);

/// A candidate landing zone: an obstacle-free circle on the ground.
struct LandingZone {
  int id = 0;
  Vec2 center_px;
  double radius_px = 0.0;
  Vec2 center_ground_m;  ///< ground frame (needs vehicle state; else relative to the camera footprint centre)
  double diameter_m = 0.0;
  double area_m2 = 0.0;
  double score = 0.0;  ///< higher is better; each detector documents its score
  /// Why a zone filter lowered or vetoed this zone ("terrain: tree crown (texture 0.31)"); empty
  /// when no filter touched it.
  std::string reason;
};
using ZoneList = std::vector<LandingZone>;

/// A tracked moving object.
struct Track {
  int id = 0;
  BoxPx box_px;
  Vec2 center_px;
  Vec2 center_ground_m;
  Vec2 velocity_px_per_s;
  Vec2 velocity_mps;  ///< ground frame
  double speed_mps = 0.0;
  double velocity_sigma_mps = 0.0;  ///< one-sigma velocity uncertainty (per axis)
  double radius_m = 0.0;            ///< half the larger box side, in metres
  int age_frames = 0;
  bool confirmed = false;
};
using TrackList = std::vector<Track>;

enum class CellState { kFree, kOccupied, kUnknown };

struct OccupancyCell {
  int row = 0;
  int col = 0;
  double mean_depth_m = std::numeric_limits<double>::quiet_NaN();
  double expected_depth_m = std::numeric_limits<double>::quiet_NaN();  ///< flat-ground expectation
  int valid_pixels = 0;
  int invalid_pixels = 0;
  double obstacle_fraction = 0.0;  ///< share of valid pixels shorter than flat ground by more than the threshold
  CellState state = CellState::kUnknown;
};

/// Output of an occupancy stage: what is below the drone and where to steer.
struct OccupancyResult {
  bool valid = false;
  int rows = 0;
  int cols = 0;
  std::vector<OccupancyCell> cells;  ///< row-major
  int freest_cell = -1;              ///< index into cells, -1 when none is known free
  Vec2 steer_direction_ground;       ///< unit vector in the ground frame (0,0 = stay)
  double steer_magnitude = 0.0;      ///< 0 (stay) .. 1 (move a full cell)
  CellState below = CellState::kUnknown;  ///< the descent column / the area right below the drone
  double rangefinder_disagreement_m = std::numeric_limits<double>::quiet_NaN();
  double highest_obstacle_m = 0.0;   ///< above ground, in the area looked at
  std::string reason;
};

enum class MissionState {
  kSearch,    ///< looking for a zone
  kSelect,    ///< a zone is chosen, checking it over a few frames
  kApproach,  ///< flying to above the zone
  kWait,      ///< holding or slowing: a moving object may reach the zone
  kDescend,   ///< final descent
  kRelocate,  ///< the spot failed; moving to another one
  kLanded,    ///< touchdown
  kHold,      ///< fail-safe: hold position (stale, missing or invalid input)
  kClimb,     ///< fail-safe: climb
  kAbort,     ///< give up
};

enum class SetpointMode { kNone, kPosition, kVelocity };

struct Setpoint {
  SetpointMode mode = SetpointMode::kNone;
  Vec3 position_m;     ///< ground frame, z = height above ground
  Vec3 velocity_mps;   ///< ground frame, z up
  double yaw_rad = 0.0;
};

struct Decision {
  MissionState state = MissionState::kHold;
  bool has_target = false;
  LandingZone target;
  Setpoint setpoint;
  std::string reason;  ///< always set: why this state
};

/// Whether this state commands the vehicle towards the ground.
inline bool isLandingState(MissionState state) {
  return state == MissionState::kDescend || state == MissionState::kLanded;
}

/// Ground truth from a simulator or an annotated recording. Kept in its own stream so that
/// detection stages never see it; sinks and evaluation tools do.
struct GroundTruthObject {
  int id = 0;
  std::string kind;  ///< "person", "cyclist", "car", ...
  Vec2 position_m;
  Vec2 velocity_mps;
  Vec2 center_px;
  Vec2 velocity_px_per_s;
  BoxPx box_px;
  double radius_m = 0.0;
  bool moving = false;
};

struct GroundTruthObstacle {
  std::string kind;  ///< "building", "tree", "car", "pole", ...
  Vec2 center_m;
  Vec2 size_m;  ///< footprint extent (x, y); a tree or pole uses x = y = diameter
  double yaw_rad = 0.0;
  double height_m = 0.0;
};

struct GroundTruth {
  bool valid = false;
  double height_m = std::numeric_limits<double>::quiet_NaN();
  double metres_per_px = std::numeric_limits<double>::quiet_NaN();  ///< at the ground, image centre
  cv::Mat free_mask;  ///< CV_8UC1, 255 where the ground is free of obstacles and objects
  std::vector<GroundTruthObject> objects;
  std::vector<GroundTruthObstacle> obstacles;
  /// Simulator touchdown report: the drone has touched down (and stays down), and whether the
  /// disc of its footprint radius was clear of every obstacle and object footprint at that moment.
  bool touched_down = false;
  bool touchdown_footprint_free = false;
  /// Horizontal distance (m) from the drone's centre to the nearest moving object's footprint
  /// (0 = above it); NaN when no object is present.
  double nearest_object_m = std::numeric_limits<double>::quiet_NaN();
};

/// Empty when `intrinsics` describe an image of cols x rows, else a message naming both sizes:
/// "<what> is 640x360 but the camera intrinsics are for 1280x720". The one check every stage that
/// projects pixels makes before trusting its input.
std::string intrinsicsSizeMismatch(const CameraIntrinsics& intrinsics, int cols, int rows, const std::string& what);

const char* toString(MissionState state);
const char* toString(CellState state);
const char* toString(SetpointMode mode);

}  // namespace safeland
