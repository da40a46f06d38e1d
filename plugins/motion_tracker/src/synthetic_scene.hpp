#pragma once
/// A small planar scene renderer for the tracker's tests, benchmark and evaluation tool: a textured
/// ground (with static "parked cars"), a downward pinhole camera on a scripted drone path, and
/// objects (discs or boxes) moving at constant ground velocity. Rendering is exact for a nadir
/// camera over flat ground (an affine map of the ground texture), with sub-pixel anti-aliased
/// objects, so every pixel displacement is known.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/types.hpp>

namespace safeland::motion::synth {

struct MovingObject {
  int id = 0;
  std::string kind = "person";
  Vec2 start_m;              ///< ground position at t = 0
  Vec2 velocity_mps;         ///< constant ground velocity
  double length_m = 0.6;     ///< along the velocity (disc: diameter)
  double width_m = 0.6;      ///< across the velocity
  bool disc = true;
  double height_m = 0.0;     ///< drawn as its top face at this height (perspective), depth = H - height
  cv::Scalar color_bgr{40, 40, 220};
};

struct SceneConfig {
  int width_px = 320;
  int height_px = 240;
  double fx_px = 250.0;
  double fps = 30.0;
  double altitude_m = 20.0;
  double climb_mps = 0.0;
  Vec2 drone_start_m;          ///< ground position of the drone at t = 0
  Vec2 drone_velocity_mps;     ///< horizontal drone velocity
  double yaw_rad = 0.0;
  double yaw_rate_rad_per_s = 0.0;
  Vec2 ground_min_m{-40.0, -30.0};  ///< textured ground extent
  Vec2 ground_max_m{40.0, 30.0};
  double texture_m_per_px = 0.05;
  double texture_contrast = 1.0;    ///< 1 = default noise contrast
  int parked_cars = 12;             ///< static high-contrast boxes on the ground
  double noise_sigma = 1.5;         ///< per-frame sensor noise, grey levels
  unsigned seed = 1;
  bool report_vehicle_state = true; ///< false: vehicle.valid = false (no prior)
  bool render_depth = false;        ///< also fill frame.depth_m (ground and object tops)
};

class Scene {
 public:
  explicit Scene(const SceneConfig& config);
  /// Use an image as the ground texture instead of the procedural one (e.g. the DUT background).
  /// `m_per_px` is its ground resolution; its top-left pixel centre sits at ground_min_m + m_per_px/2.
  void setTexture(const cv::Mat& texture_bgr, double m_per_px);
  void addObject(const MovingObject& object) { objects_.push_back(object); }
  const SceneConfig& config() const { return cfg_; }
  CameraIntrinsics intrinsics() const;
  /// The drone state at time t_s.
  VehicleState vehicleAt(double t_s) const;
  double altitudeAt(double t_s) const { return cfg_.altitude_m + cfg_.climb_mps * t_s; }
  /// Render frame `index` (time index / fps) into `frame` and `truth`.
  void render(int index, Frame& frame, GroundTruth& truth);
  /// Draw a custom object at an explicit ground pose (used for trajectory replays).
  void drawObject(cv::Mat& image, const Vec2& center_m, double heading_rad, double length_m, double width_m,
                  bool disc, const cv::Scalar& color, double altitude_m, const VehicleState& vehicle) const;
  /// Render the background only (no objects) at time t_s.
  void renderGround(double t_s, cv::Mat& image, VehicleState& vehicle, double& altitude_m);
  /// Add sensor noise in place.
  void addNoise(cv::Mat& image);

 private:
  SceneConfig cfg_;
  cv::Mat texture_;
  double texture_m_per_px_ = 0.05;
  std::vector<MovingObject> objects_;
  cv::Mat noise_;
  cv::RNG rng_;
};

}  // namespace safeland::motion::synth
