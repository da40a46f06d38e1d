/// safeland.source.sim_scene: nadir camera over a simulated scene with exact ground truth, a
/// point-mass drone that follows setpoints in closed loop, depth and range-finder models.
/// See README.md for the parameters, the scenario format and the sensor models.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/camera_model.hpp>
#include <safeland/data_dir.hpp>
#include <safeland/input_files.hpp>
#include <safeland/plugin.hpp>

#include "renderer.hpp"
#include "scenario.hpp"

namespace {

using safeland::ParamSpec;
using safeland::Status;
using safeland::Vec2;
using safeland::Vec3;
namespace sim = safeland::sim;

constexpr double kTouchdownHeightM = 0.05;
constexpr int kNoisePadPx = 32;

/// The parameters, one line each. Unset = the scenario file's value; the old spelling -1 still
/// means unset, with a deprecation warning.
struct SimConfig {
  std::string scenario, set, data_dir, control, camera_model, distortion_coeffs, calibration_file;
  std::optional<long long> random_seed, seed;
  std::optional<int> width_px, height_px, depth, motion_blur;
  std::optional<double> fx_px, fps, start_height_m, max_duration_s, stop_after_landed_s;
  std::optional<double> max_horizontal_speed_mps, max_vertical_speed_mps, max_accel_mps2, drone_radius_m;
  std::optional<double> depth_noise_k, depth_invalid_fraction, depth_max_range_m, rangefinder_noise_m;
  std::optional<double> rangefinder_dropout_probability, image_noise_sigma, exposure_s, ground_m_per_px, hfov_deg;
  double render_scale = 1.0;
};

const safeland::ParamTable<SimConfig>& simParams() {
  using C = SimConfig;
  static const safeland::ParamTable<C> table = [] {
    safeland::ParamTable<C> t;
    t.path(&C::scenario, "scenario", "scenario YAML; empty = built-in default scene; 'random' = random scene");
    t.optional(&C::random_seed, "random_seed", -1, "", ">= 0: generate a random dynamic scene from this seed").atLeast(-1);
    t.optional(&C::seed, "seed", -1, "", "noise/texture seed; unset = scenario's seed").atLeast(-1);
    t.add(&C::set, "set", "", "';'-separated scenario overrides key.path=yaml_value");
    t.path(&C::data_dir, "data_dir", "substituted for ${data_dir}; empty = $SAFELAND_DATA_DIR or ../shared/data");
    t.optional(&C::width_px, "width_px", -1, "px", "image width; unset = scenario (1280)").range(-1, 8192);
    t.optional(&C::height_px, "height_px", -1, "px", "image height; unset = scenario (720)").range(-1, 8192);
    t.optional(&C::fx_px, "fx_px", -1, "px", "focal length fx = fy; unset = scenario (1000)").atLeast(-1);
    t.optional(&C::fps, "fps", -1, "Hz", "frame and simulation rate; unset = scenario (30)").range(-1, 1000);
    t.add(&C::render_scale, "render_scale", "", "scales width, height and fx").range(0.05, 4.0);
    t.optional(&C::start_height_m, "start_height_m", -1, "m", "start height; unset = scenario").atLeast(-1);
    t.optional(&C::max_duration_s, "max_duration_s", -1, "s", "end of stream after this time; unset = scenario (300)").atLeast(-1);
    t.optional(&C::stop_after_landed_s, "stop_after_landed_s", -1, "s", "end of stream this long after touchdown; unset = scenario (1)").atLeast(-1);
    t.add(&C::control, "control", "", "auto | feedback | script; empty = scenario (auto)").oneOf({"", "auto", "feedback", "script"});
    t.optional(&C::max_horizontal_speed_mps, "max_horizontal_speed_mps", -1, "m/s", "horizontal speed limit; unset = scenario (5)").atLeast(-1);
    t.optional(&C::max_vertical_speed_mps, "max_vertical_speed_mps", -1, "m/s", "vertical speed limit; unset = scenario (2)").atLeast(-1);
    t.optional(&C::max_accel_mps2, "max_accel_mps2", -1, "m/s^2", "acceleration limit; unset = scenario (3)").atLeast(-1);
    t.optional(&C::drone_radius_m, "drone_radius_m", -1, "m", "touchdown footprint radius; unset = scenario (0.5)").atLeast(-1);
    t.optional(&C::depth, "depth", -1, "", "depth image: 1 on, 0 off; unset = scenario (on)").range(-1, 1);
    t.optional(&C::depth_noise_k, "depth_noise_k", -1, "1/m", "depth noise sigma = k z^2; unset = scenario (0.001)").atLeast(-1);
    t.optional(&C::depth_invalid_fraction, "depth_invalid_fraction", -1, "", "fraction of NaN depth pixels; unset = scenario (0)").range(-1, 1);
    t.optional(&C::depth_max_range_m, "depth_max_range_m", -1, "m", "depth beyond is NaN; unset = scenario (40)").atLeast(-1);
    t.optional(&C::rangefinder_noise_m, "rangefinder_noise_m", -1, "m", "range finder noise sigma; unset = scenario (0.02)").atLeast(-1);
    t.optional(&C::rangefinder_dropout_probability, "rangefinder_dropout_probability", -1, "", "probability of no reading; unset = scenario (0)").range(-1, 1);
    t.optional(&C::image_noise_sigma, "image_noise_sigma", -1, "DN", "image noise sigma; unset = scenario (2)").atLeast(-1);
    t.optional(&C::motion_blur, "motion_blur", -1, "", "motion blur: 1 on, 0 off; unset = scenario (off)").range(-1, 1);
    t.optional(&C::exposure_s, "exposure_s", -1, "s", "exposure for motion blur; unset = scenario (0.01)").atLeast(-1);
    t.optional(&C::ground_m_per_px, "ground_m_per_px", -1, "m/px", "ground mosaic resolution; unset = scenario (0.025)").atLeast(-1);
    t.add(&C::camera_model, "camera_model", "", "lens: pinhole, radtan or fisheye (docs/cameras.md); empty = scenario (pinhole)")
        .oneOf({"", "pinhole", "radtan", "fisheye"});
    t.add(&C::distortion_coeffs, "distortion_coeffs", "", "lens coefficients, comma-separated: radtan k1,k2,p1,p2[,k3]; fisheye k1,k2,k3,k4; empty = scenario");
    t.path(&C::calibration_file, "calibration_file", "OpenCV or ROS camera_info calibration YAML (fx, fy, cx, cy, lens); empty = scenario");
    t.optional(&C::hfov_deg, "hfov_deg", -1, "deg", "horizontal field of view through the lens, sets fx; unset = scenario (fx_px)").atLeast(-1);
    return t;
  }();
  return table;
}

Vec2 rotate(Vec2 v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}

/// One row of the depth model: z + k z^2 * gauss, NaN where uniform < invalid_fraction, beyond
/// max_range or not positive.
SAFELAND_SIM_CLONES void depthNoiseRow(float* d, const float* gauss, const float* uniform, int n, float k, float frac,
                                       float max_range) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int x = 0; x < n; ++x) {
    const float z = d[x];
    const float v = std::max(z + k * z * z * gauss[x], 1e-3f);
    d[x] = (uniform[x] < frac || z > max_range || !(z > 0.0f)) ? nan : v;
  }
}

/// Scene simulator source.
class SimSceneSource final : public safeland::SourceStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(
        safeland::StageKind::kSource, "safeland.source.sim_scene",
        "scene simulator: nadir camera, depth, range finder, closed-loop drone, exact ground truth", simParams().specs());
  }

  Status configure(const safeland::Params& p) override {
    const SimConfig c = simParams().read(p);
    YAML::Node doc;
    std::string base_dir;
    const std::string& scenario = c.scenario;
    const bool random = c.random_seed || std::filesystem::path(scenario).filename() == "random";
    if (random) {
      const long long rs = c.random_seed ? *c.random_seed : std::max(0LL, c.seed.value_or(0));
      if (Status st = sim::randomScenarioDocument(static_cast<std::uint32_t>(rs), YAML::Node(), doc); !st.isOk()) return st;
    } else if (!scenario.empty()) {
      if (!std::filesystem::exists(scenario)) return Status::invalidInput("sim_scene: scenario file not found: " + scenario);
      // A device, a FIFO or a huge file is refused before reading (YAML::LoadFile would read /dev/zero for ever).
      std::string text;
      if (Status st = safeland::readRegularFile(scenario, safeland::kMaxScenarioFileBytes, "sim_scene: scenario", text); !st.isOk())
        return st;
      base_dir = std::filesystem::path(scenario).parent_path().string();
      if (Status st = sim::scenarioDocumentFromText(text, scenario, doc); !st.isOk()) return st;
    }
    if (!doc || doc.IsNull()) doc = YAML::Node(YAML::NodeType::Map);
    if (!doc.IsMap()) return Status::invalidInput("sim_scene: scenario " + scenario + " is not a YAML map");

    // Explicit params override the scenario (unset / empty = keep the scenario's value). A section
    // of the scenario that is not a map is refused (the first one found), not replaced.
    Status section_error = Status::ok();
    auto put = [&](std::initializer_list<const char*> keys, const YAML::Node& value) {
      if (!section_error.isOk()) return;
      const std::vector<std::string> path(keys.begin(), keys.end());
      YAML::Node parent;
      if (Status st = sim::walkKeyPath(doc, {path.begin(), path.end() - 1}, sim::KeySteps::kMapsOnly, parent); !st.isOk()) {
        section_error = Status::invalidInput("sim_scene: cannot set " + sim::joinPath(path) + " from the parameters: " +
                                             st.message() + (scenario.empty() ? "" : " (in " + scenario + ")"));
        return;
      }
      parent[path.back()] = value;
    };
    auto setReal = [&](auto value, std::initializer_list<const char*> keys) {
      if (value) put(keys, YAML::Node(static_cast<double>(*value)));
    };
    setReal(c.width_px, {"camera", "width_px"});
    setReal(c.height_px, {"camera", "height_px"});
    setReal(c.fx_px, {"camera", "fx_px"});
    setReal(c.fps, {"camera", "fps"});
    setReal(c.max_duration_s, {"run", "max_duration_s"});
    setReal(c.stop_after_landed_s, {"run", "stop_after_landed_s"});
    setReal(c.max_horizontal_speed_mps, {"drone", "max_horizontal_speed_mps"});
    setReal(c.max_vertical_speed_mps, {"drone", "max_vertical_speed_mps"});
    setReal(c.max_accel_mps2, {"drone", "max_accel_mps2"});
    setReal(c.drone_radius_m, {"drone", "radius_m"});
    setReal(c.depth_noise_k, {"sensors", "depth", "noise_k"});
    setReal(c.depth_invalid_fraction, {"sensors", "depth", "invalid_fraction"});
    setReal(c.depth_max_range_m, {"sensors", "depth", "max_range_m"});
    setReal(c.rangefinder_noise_m, {"sensors", "rangefinder", "noise_m"});
    setReal(c.rangefinder_dropout_probability, {"sensors", "rangefinder", "dropout_probability"});
    setReal(c.image_noise_sigma, {"sensors", "image", "noise_sigma"});
    setReal(c.exposure_s, {"sensors", "image", "exposure_s"});
    setReal(c.ground_m_per_px, {"ground", "m_per_px"});
    if (c.depth) put({"sensors", "depth", "enabled"}, YAML::Node(*c.depth == 1));
    if (c.motion_blur) put({"sensors", "image", "motion_blur"}, YAML::Node(*c.motion_blur == 1));
    if (!c.control.empty()) put({"drone", "control"}, YAML::Node(c.control));
    if (c.start_height_m) {
      YAML::Node start(YAML::NodeType::Sequence);
      const YAML::Node drone = doc["drone"];
      const YAML::Node old = drone.IsMap() ? drone["start_m"] : YAML::Node();
      const bool has = old && old.IsSequence() && old.size() == 3;
      start.push_back(has ? old[0].as<double>(0.0) : 0.0);
      start.push_back(has ? old[1].as<double>(0.0) : 0.0);
      start.push_back(*c.start_height_m);
      put({"drone", "start_m"}, start);
    }
    if (!c.camera_model.empty()) put({"camera", "model"}, YAML::Node(c.camera_model));
    if (!c.distortion_coeffs.empty()) {
      // The numbers as given; the scenario parser checks them against camera.model.
      std::string t = c.distortion_coeffs;
      for (char& ch : t)
        if (ch == ',' || ch == '[' || ch == ']') ch = ' ';
      std::istringstream in(t);
      YAML::Node list(YAML::NodeType::Sequence);
      for (std::string word; in >> word;) {
        char* end = nullptr;
        const double v = std::strtod(word.c_str(), &end);
        if (end == word.c_str() || *end != '\0' || !std::isfinite(v))
          return Status::invalidInput("sim_scene: parameter 'distortion_coeffs': '" + word + "' is not a number");
        list.push_back(v);
      }
      put({"camera", "distortion"}, list);
    }
    if (!c.calibration_file.empty()) put({"camera", "calibration_file"}, YAML::Node(c.calibration_file));
    setReal(c.hfov_deg, {"camera", "hfov_deg"});
    if (!section_error.isOk()) return section_error;
    if (Status st = sim::applyOverrides(doc, c.set); !st.isOk()) return st;

    const std::string data_dir = c.data_dir.empty() ? safeland::sharedDataDir() : c.data_dir;
    if (Status st = sim::parseScenario(doc, base_dir, data_dir, scn_); !st.isOk()) {
      return Status::invalidInput(st.message() + (scenario.empty() ? "" : " (in " + scenario + ")"));
    }
    const double scale = c.render_scale;
    width_px_ = std::max(16, static_cast<int>(std::lround(scn_.width_px * scale)));
    height_px_ = std::max(16, static_cast<int>(std::lround(scn_.height_px * scale)));
    intrinsics_ = safeland::makeIntrinsics(width_px_, height_px_, scn_.fx_px * scale);
    if (Status st = setupLens(); !st.isOk()) return st;
    if (!intrinsics_.isValid()) return Status::invalidInput("sim_scene: invalid intrinsics");
    seed_ = c.seed ? static_cast<std::uint32_t>(*c.seed) : scn_.seed;

    // A smaller render keeps the mosaic's texel-to-pixel ratio (and saves build time and memory),
    // unless the resolution was set explicitly.
    const double mosaic_m_per_px =
        scn_.ground_m_per_px / (c.ground_m_per_px.value_or(0.0) > 0 ? 1.0 : std::min(scale, 1.0));
    if (Status st = mosaic_.build(scn_, seed_, mosaic_m_per_px, scn_.start_yaw_rad); !st.isOk()) return st;
    painter_.setSun(scn_.sun_azimuth_rad, scn_.sun_elevation_rad, scn_.shadow_strength);
    painter_.setRoofTexture(scn_.roof_texture_per_m2);
    statics_.clear();
    for (const auto& o : scn_.obstacles) {
      sim::PrismInstance inst;
      inst.shape = &o.shape;
      inst.footprint = sim::footprintPolygon(o.shape, o.center_m, o.yaw_rad);
      inst.height_m = o.shape.height_m;
      inst.draw_image = o.draw_image;
      statics_.push_back(std::move(inst));
    }
    buildNoiseFields();
    reset();
    return Status::ok();
  }

  void reset() override {
    rng_.seed(seed_ * 2246822519u + 3266489917u);
    sequence_ = 0;
    position_ = scn_.start_m;
    velocity_ = {};
    have_decision_ = false;
    decision_ = {};
    touched_down_ = false;
    touchdown_free_ = false;
    touchdown_time_s_ = 0.0;
  }

  void applyFeedback(const safeland::Decision& decision) override {
    decision_ = decision;
    have_decision_ = true;
  }

  Status read(safeland::Frame& frame, safeland::GroundTruth& truth) override {
    const double dt = 1.0 / scn_.fps;
    const double t = sequence_ * dt;
    if (t > scn_.max_duration_s + 1e-9) return Status::endOfStream();
    if (touched_down_ && t - touchdown_time_s_ > scn_.stop_after_landed_s + 1e-9) return Status::endOfStream();
    if (sequence_ > 0) step(t - dt, dt);

    frame.sequence = sequence_;
    frame.time_s = t;
    frame.intrinsics = intrinsics_;
    frame.vehicle.valid = true;
    frame.vehicle.position_m = position_;
    frame.vehicle.velocity_mps = velocity_;
    frame.vehicle.yaw_rad = scn_.start_yaw_rad;
    render(t, frame, truth);
    ++sequence_;
    return Status::ok();
  }

 private:
  // --- dynamics -----------------------------------------------------------------------------

  /// Command in force at time t: desired velocity and whether it points down.
  Vec3 desiredVelocity(double t, bool& descending) const {
    safeland::Setpoint sp;
    bool landed_state = false;
    const bool use_decision = scn_.control == "feedback" || (scn_.control == "auto" && have_decision_);
    if (use_decision) {
      sp = decision_.setpoint;
      landed_state = decision_.state == safeland::MissionState::kLanded;
      descending = safeland::isLandingState(decision_.state);
    } else {
      for (const auto& s : scn_.script) {
        if (t < s.until_s) {
          sp.mode = s.mode;
          (s.mode == safeland::SetpointMode::kPosition ? sp.position_m : sp.velocity_mps) = s.value;
          break;
        }
      }
      if (!scn_.script.empty() && t >= scn_.script.back().until_s) {
        const auto& s = scn_.script.back();
        sp.mode = s.mode;
        (s.mode == safeland::SetpointMode::kPosition ? sp.position_m : sp.velocity_mps) = s.value;
      }
    }
    Vec3 v{};
    if (sp.mode == safeland::SetpointMode::kPosition) {
      v = {scn_.position_gain * (sp.position_m.x - position_.x), scn_.position_gain * (sp.position_m.y - position_.y),
           scn_.position_gain * (sp.position_m.z - position_.z)};
    } else if (sp.mode == safeland::SetpointMode::kVelocity) {
      v = sp.velocity_mps;
    } else if (landed_state) {
      v = {0.0, 0.0, -scn_.max_vertical_speed_mps};
    }
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) v = {};  // bad setpoint: hover
    const double hs = std::hypot(v.x, v.y);
    if (hs > scn_.max_horizontal_speed_mps) {
      v.x *= scn_.max_horizontal_speed_mps / hs;
      v.y *= scn_.max_horizontal_speed_mps / hs;
    }
    v.z = std::clamp(v.z, -scn_.max_vertical_speed_mps, scn_.max_vertical_speed_mps);
    descending = descending || v.z < -1e-6;
    return v;
  }

  /// Height of the static surface (roof, car, tree top) under a ground point, 0 = ground.
  double supportHeight(Vec2 p) const {
    double h = 0.0;
    for (const auto& s : statics_)
      if (s.height_m > h && sim::pointInConvexPolygon(s.footprint, p)) h = s.height_m;
    return h;
  }

  void step(double t, double dt) {
    if (touched_down_) {
      velocity_ = {};
      return;
    }
    bool descending = false;
    const Vec3 vd = desiredVelocity(t, descending);
    Vec3 a{(vd.x - velocity_.x) / dt, (vd.y - velocity_.y) / dt, (vd.z - velocity_.z) / dt};
    const double an = std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
    if (an > scn_.max_accel_mps2) {
      const double k = scn_.max_accel_mps2 / an;
      a = {a.x * k, a.y * k, a.z * k};
    }
    velocity_ = {velocity_.x + a.x * dt, velocity_.y + a.y * dt, velocity_.z + a.z * dt};
    position_ = {position_.x + velocity_.x * dt, position_.y + velocity_.y * dt, position_.z + velocity_.z * dt};
    const double support = supportHeight({position_.x, position_.y});
    if (position_.z <= support) {
      position_.z = support;
      velocity_.z = std::max(velocity_.z, 0.0);
    }
    if (descending && position_.z - support <= kTouchdownHeightM) {
      touched_down_ = true;
      touchdown_time_s_ = t + dt;
      velocity_ = {};
      touchdown_free_ = footprintFree({position_.x, position_.y}, t + dt);
    }
  }

  bool footprintFree(Vec2 c, double t) const {
    for (const auto& s : statics_)
      if (sim::distanceToPolygon(s.footprint, c) < scn_.drone_radius_m) return false;
    for (const auto& o : scn_.objects) {
      const sim::ObjectPose pose = sim::objectPoseAt(o, t);
      if (!pose.present) continue;
      if (sim::distanceToPolygon(sim::footprintPolygon(o.shape, pose.position_m, pose.heading_rad), c) <
          scn_.drone_radius_m)
        return false;
    }
    return true;
  }

  // --- sensors ------------------------------------------------------------------------------

  void buildNoiseFields() {
    cv::RNG rng(seed_ * 1103515245u + 12345u);
    const int w = width_px_ + kNoisePadPx, h = height_px_ + kNoisePadPx;
    depth_gauss_.release();
    depth_uniform_.release();
    if (scn_.depth_enabled) {
      depth_gauss_.create(h, w, CV_32FC1);
      rng.fill(depth_gauss_, cv::RNG::NORMAL, 0.0, 1.0);
      depth_uniform_.create(h, w, CV_32FC1);
      rng.fill(depth_uniform_, cv::RNG::UNIFORM, 0.0, 1.0);
    }
    noise_pos_.release();
    noise_neg_.release();
    if (scn_.image_noise_sigma > 0) {
      cv::Mat n(h, w, CV_32FC3);
      rng.fill(n, cv::RNG::NORMAL, 0.0, scn_.image_noise_sigma);
      cv::Mat pos = cv::max(n, 0.0), neg = cv::max(-n, 0.0);
      pos.convertTo(noise_pos_, CV_8UC3);
      neg.convertTo(noise_neg_, CV_8UC3);
    }
  }

  cv::Rect noiseWindow() {
    std::uniform_int_distribution<int> d(0, kNoisePadPx);
    const int x = d(rng_), y = d(rng_);
    return {x, y, width_px_, height_px_};
  }

  /// The lens of the scenario (camera.model / distortion / calibration_file / hfov_deg): sets the
  /// frame intrinsics and, for anything but today's ideal pinhole, the wider pinhole the scene is
  /// rendered into and the maps from it to the output image (computed once, here).
  Status setupLens() {
    lens_ = !scn_.camera_calibration_file.empty() || scn_.camera_model != "pinhole" || scn_.camera_hfov_deg > 0;
    if (!lens_) return Status::ok();
    if (!scn_.camera_calibration_file.empty()) {
      safeland::CameraIntrinsics cal;
      if (Status st = safeland::loadCameraCalibration(scn_.camera_calibration_file, cal); !st.isOk())
        return Status::invalidInput("sim_scene: camera.calibration_file: " + st.message());
      if (Status st = safeland::scaleCalibration("sim_scene: camera.calibration_file " + scn_.camera_calibration_file, cal,
                                                 width_px_, height_px_, intrinsics_);
          !st.isOk())
        return st;
    } else if (scn_.camera_model != "pinhole") {
      // The scenario parser checked the name and the number of coefficients.
      safeland::DistortionModel m = safeland::DistortionModel::kNone;
      safeland::distortionModelFromName(scn_.camera_model, m);
      intrinsics_.distortion = m;
      intrinsics_.distortion_coeffs = {};
      for (size_t i = 0; i < scn_.camera_distortion.size() && i < 5; ++i) intrinsics_.distortion_coeffs[i] = scn_.camera_distortion[i];
    }
    if (scn_.camera_hfov_deg > 0) {
      // fx that puts the ray at hfov/2 off axis on the image's left and right edge pixels.
      const double half = 0.5 * scn_.camera_hfov_deg * M_PI / 180.0;
      if (!(half < M_PI / 2 - 1e-6)) return Status::invalidInput("sim_scene: camera.hfov_deg must be below 180");
      safeland::CameraIntrinsics unit = intrinsics_;
      unit.fx_px = unit.fy_px = 1.0;
      unit.cx_px = unit.cy_px = 0.0;
      const double x_d = safeland::CameraModel(unit).rayToPixel({std::tan(half), 0.0}).x;
      if (!(x_d > 0)) return Status::invalidInput("sim_scene: camera.hfov_deg: the lens model does not reach that angle");
      intrinsics_.fx_px = intrinsics_.fy_px = intrinsics_.cx_px / x_d;
    }
    if (!intrinsics_.isValid()) return Status::invalidInput("sim_scene: invalid intrinsics");

    // Every output pixel's ray, then the wider pinhole (focal = the lens's centre focal, so no
    // resolution is lost at the centre) that holds every ray within max_render_angle_deg.
    const safeland::CameraModel model(intrinsics_);
    std::vector<Vec2> pixels;
    pixels.reserve(static_cast<size_t>(width_px_) * height_px_);
    for (int v = 0; v < height_px_; ++v)
      for (int u = 0; u < width_px_; ++u) pixels.push_back({static_cast<double>(u), static_cast<double>(v)});
    const std::vector<Vec2> rays = model.pixelsToRays(pixels);
    const double tan_max = std::tan(scn_.max_render_angle_deg * M_PI / 180.0);
    double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
    auto usable = [&](const Vec2& r) { return std::isfinite(r.x) && std::hypot(r.x, r.y) <= tan_max; };
    for (const Vec2& r : rays)
      if (usable(r)) x0 = std::min(x0, r.x), x1 = std::max(x1, r.x), y0 = std::min(y0, r.y), y1 = std::max(y1, r.y);
    double f = std::max(intrinsics_.fx_px, intrinsics_.fy_px);
    const double budget = scn_.max_render_mpx * 1e6;
    if ((x1 - x0) * (y1 - y0) * f * f > budget) f = std::sqrt(budget / ((x1 - x0) * (y1 - y0)));
    render_fx_px_ = f;
    render_cx_px_ = -x0 * f + 2.0;  // two pixels of margin for the bilinear remap
    render_cy_px_ = -y0 * f + 2.0;
    render_width_px_ = static_cast<int>(std::ceil((x1 - x0) * f)) + 5;
    render_height_px_ = static_cast<int>(std::ceil((y1 - y0) * f)) + 5;
    map_x_.create(height_px_, width_px_, CV_32FC1);
    map_y_.create(height_px_, width_px_, CV_32FC1);
    for (int v = 0, i = 0; v < height_px_; ++v)
      for (int u = 0; u < width_px_; ++u, ++i) {
        const Vec2& r = rays[static_cast<size_t>(i)];
        const bool ok = usable(r);
        map_x_.at<float>(v, u) = ok ? static_cast<float>(r.x * f + render_cx_px_) : -10.0f;
        map_y_.at<float>(v, u) = ok ? static_cast<float>(r.y * f + render_cy_px_) : -10.0f;
      }
    return Status::ok();
  }

  /// The output-image box of a box drawn in the wider pinhole (its outline through the lens).
  cv::Rect lensBox(const cv::Rect& b) const {
    if (b.empty()) return {};
    const safeland::CameraModel model(intrinsics_);
    std::vector<Vec2> rays;
    const int n = 16;
    for (int i = 0; i <= n; ++i) {
      const double a = b.x + b.width * static_cast<double>(i) / n, c = b.y + b.height * static_cast<double>(i) / n;
      for (Vec2 p : {Vec2{a, static_cast<double>(b.y)}, Vec2{a, static_cast<double>(b.y + b.height)},
                     Vec2{static_cast<double>(b.x), c}, Vec2{static_cast<double>(b.x + b.width), c}})
        rays.push_back({(p.x - render_cx_px_) / render_fx_px_, (p.y - render_cy_px_) / render_fx_px_});
    }
    double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
    for (const Vec2& p : model.raysToPixels(rays))
      if (std::isfinite(p.x) && std::isfinite(p.y))
        u0 = std::min(u0, p.x), v0 = std::min(v0, p.y), u1 = std::max(u1, p.x), v1 = std::max(v1, p.y);
    if (!(u0 <= u1)) return {};
    const cv::Rect r(static_cast<int>(std::floor(u0)), static_cast<int>(std::floor(v0)),
                     static_cast<int>(std::ceil(u1) - std::floor(u0)) + 1, static_cast<int>(std::ceil(v1) - std::floor(v0)) + 1);
    return r & cv::Rect(0, 0, width_px_, height_px_);
  }

  void render(double t, safeland::Frame& frame, safeland::GroundTruth& truth) {
    sim::CameraPose cam;
    cam.fx_px = lens_ ? render_fx_px_ : intrinsics_.fx_px;
    cam.cx_px = lens_ ? render_cx_px_ : intrinsics_.cx_px;
    cam.cy_px = lens_ ? render_cy_px_ : intrinsics_.cy_px;
    cam.width_px = lens_ ? render_width_px_ : width_px_;
    cam.height_px = lens_ ? render_height_px_ : height_px_;
    cam.position_m = {position_.x, position_.y};
    cam.height_m = std::max(position_.z, 1e-3);
    cam.yaw_rad = scn_.start_yaw_rad;
    const double H = cam.height_m;

    // With a lens the scene is drawn into the wider pinhole, then remapped to the output below.
    cv::Mat& image = lens_ ? render_image_ : frame.image_bgr;
    cv::Mat& depth_img = lens_ ? render_depth_ : frame.depth_m;
    cv::Mat& free_mask = lens_ ? render_free_ : truth.free_mask;
    mosaic_.render(cam, image);
    cv::Mat* depth = nullptr;
    if (scn_.depth_enabled) {
      depth_img.create(cam.height_px, cam.width_px, CV_32FC1);
      depth_img.setTo(cv::Scalar(H));
      depth = &depth_img;
    } else {
      frame.depth_m.release();
    }
    free_mask.create(cam.height_px, cam.width_px, CV_8UC1);
    free_mask.setTo(cv::Scalar(255));

    // Moving objects at time t.
    moving_.clear();
    poses_.clear();
    for (size_t i = 0; i < scn_.objects.size(); ++i) {
      const auto& o = scn_.objects[i];
      const sim::ObjectPose pose = sim::objectPoseAt(o, t);
      poses_.push_back(pose);
      if (!pose.present) continue;
      sim::PrismInstance inst;
      inst.shape = &o.shape;
      inst.footprint = sim::footprintPolygon(o.shape, pose.position_m, pose.heading_rad);
      inst.height_m = o.shape.height_m;
      inst.object_index = static_cast<int>(i);
      moving_.push_back(std::move(inst));
    }
    // Visible prisms, far (low) to near (high).
    order_.clear();
    const double view_r = lens_ ? std::hypot(std::max(cam.cx_px, cam.width_px - cam.cx_px), std::max(cam.cy_px, cam.height_px - cam.cy_px)) / cam.fx_px
                                : 0.5 * std::hypot(width_px_, height_px_) / cam.fx_px;  // metres per metre of range
    auto visible = [&](const sim::PrismInstance& s) {
      double cx = 0, cy = 0, r = 0;
      for (const auto& v : s.footprint) cx += v.x / s.footprint.size(), cy += v.y / s.footprint.size();
      for (const auto& v : s.footprint) r = std::max(r, std::hypot(v.x - cx, v.y - cy));
      const double d = std::hypot(cx - cam.position_m.x, cy - cam.position_m.y);
      const double range = std::max(H - std::min(s.height_m, H - 0.02), 0.02);
      return d - r <= view_r * std::max(range, H) + 1.0;
    };
    for (const auto& s : statics_)
      if (visible(s)) order_.push_back(&s);
    for (const auto& m : moving_) {
      if (!visible(m)) continue;
      order_.push_back(&m);
      painter_.drawShadow(cam, m, image);
    }
    std::stable_sort(order_.begin(), order_.end(),
                     [](const sim::PrismInstance* a, const sim::PrismInstance* b) { return a->height_m < b->height_m; });
    boxes_.assign(scn_.objects.size(), cv::Rect());
    for (const auto* inst : order_) {
      const cv::Rect box = painter_.draw(cam, *inst, image, depth, free_mask);
      if (inst->object_index >= 0) boxes_[inst->object_index] = lens_ ? lensBox(box) : box;
    }
    if (lens_) {
      // Each output pixel takes the wider pinhole's value along its own ray: bilinear for the image,
      // nearest for the free mask (stays 0/255) and the depth (no blend across a roof edge); rays
      // past max_render_angle_deg read the border: black, not free, no depth.
      cv::remap(render_image_, frame.image_bgr, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
      cv::remap(render_free_, truth.free_mask, map_x_, map_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
      if (depth) {
        cv::remap(render_depth_, frame.depth_m, map_x_, map_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                  cv::Scalar(std::numeric_limits<double>::quiet_NaN()));
        depth = &frame.depth_m;
      }
    }

    // Sensor effects.
    cv::Mat& out = frame.image_bgr;
    if (scn_.motion_blur && scn_.exposure_s > 0) applyMotionBlur(cam, out);
    if (!noise_pos_.empty()) {
      cv::add(out, noise_pos_(noiseWindow()), out);
      cv::subtract(out, noise_neg_(noiseWindow()), out);
    }
    if (depth) applyDepthNoise(*depth);

    // Range finder: distance straight down to whatever is below the drone's centre.
    double below = supportHeight(cam.position_m);
    for (const auto& m : moving_)
      if (m.height_m > below && sim::pointInConvexPolygon(m.footprint, cam.position_m)) below = m.height_m;
    const double range = position_.z - below;
    std::normal_distribution<double> rf_noise(0.0, 1.0);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const double noise = rf_noise(rng_) * scn_.rangefinder_noise_m;
    const bool dropout = uni(rng_) < scn_.rangefinder_dropout_probability;
    if (dropout || range < scn_.rangefinder_min_range_m || range > scn_.rangefinder_max_range_m) {
      frame.rangefinder_altitude_m.reset();
    } else {
      frame.rangefinder_altitude_m = std::max(0.0, range + noise);
    }

    // Ground truth.
    truth.valid = true;
    truth.height_m = position_.z;
    truth.metres_per_px = position_.z / intrinsics_.fx_px;  // at the image centre
    truth.objects.clear();
    truth.nearest_object_m = std::numeric_limits<double>::quiet_NaN();
    const Vec2 me{position_.x, position_.y};
    for (size_t i = 0; i < scn_.objects.size(); ++i) {
      const auto& pose = poses_[i];
      if (!pose.present) continue;
      const auto& o = scn_.objects[i];
      safeland::GroundTruthObject g;
      g.id = o.id;
      g.kind = o.shape.kind;
      g.position_m = pose.position_m;
      g.velocity_mps = pose.velocity_mps;
      if (lens_) {
        // Through the lens: the pixel of the footprint centre, and its image motion over 1 ms.
        const safeland::CameraModel model(intrinsics_);
        safeland::VehicleState me_state;
        me_state.position_m = position_;
        me_state.yaw_rad = cam.yaw_rad;
        const double dt_s = 1e-3;
        g.center_px = model.groundToPixel(pose.position_m, H, me_state);
        const Vec2 later = model.groundToPixel(
            {pose.position_m.x + pose.velocity_mps.x * dt_s, pose.position_m.y + pose.velocity_mps.y * dt_s}, H, me_state);
        g.velocity_px_per_s = {(later.x - g.center_px.x) / dt_s, (later.y - g.center_px.y) / dt_s};
      } else {
        const cv::Point2d c = cam.project(pose.position_m, 0.0);
        g.center_px = {c.x, c.y};
        const Vec2 vc = rotate(pose.velocity_mps, -cam.yaw_rad);
        g.velocity_px_per_s = {vc.x * cam.fx_px / H, vc.y * cam.fx_px / H};
      }
      const cv::Rect& b = boxes_[i];
      g.box_px = {static_cast<double>(b.x), static_cast<double>(b.y), static_cast<double>(b.width),
                  static_cast<double>(b.height)};
      g.radius_m = 0.5 * std::max(o.shape.size_m.x, o.shape.size_m.y);
      g.moving = std::hypot(pose.velocity_mps.x, pose.velocity_mps.y) > 1e-6;
      truth.objects.push_back(g);
      const double d = sim::distanceToPolygon(sim::footprintPolygon(o.shape, pose.position_m, pose.heading_rad), me);
      if (!(truth.nearest_object_m <= d)) truth.nearest_object_m = d;
    }
    truth.obstacles.clear();
    for (const auto& o : scn_.obstacles)
      truth.obstacles.push_back({o.shape.kind, o.center_m, o.shape.size_m, o.yaw_rad, o.shape.height_m});
    truth.touched_down = touched_down_;
    truth.touchdown_footprint_free = touched_down_ && touchdown_free_;
  }

  void applyMotionBlur(const sim::CameraPose& cam, cv::Mat& image) {
    const Vec2 vc = rotate({velocity_.x, velocity_.y}, -cam.yaw_rad);
    const double ux = -vc.x * cam.fx_px / cam.height_m * scn_.exposure_s;
    const double uy = -vc.y * cam.fx_px / cam.height_m * scn_.exposure_s;
    const double len = std::hypot(ux, uy);
    if (len < 1.0) return;
    const int k = std::min(2 * static_cast<int>(std::ceil(len / 2)) + 1, 61);
    blur_kernel_.create(k, k, CV_32FC1);
    blur_kernel_.setTo(0);
    const double c = (k - 1) / 2.0;
    const int steps = static_cast<int>(std::ceil(len)) * 4 + 1;
    for (int i = 0; i < steps; ++i) {
      const double f = static_cast<double>(i) / (steps - 1) - 0.5;
      const int x = static_cast<int>(std::lround(c + f * ux)), y = static_cast<int>(std::lround(c + f * uy));
      if (x >= 0 && y >= 0 && x < k && y < k) blur_kernel_.at<float>(y, x) += 1.0f;
    }
    blur_kernel_ /= cv::sum(blur_kernel_)[0];
    cv::filter2D(image, image, -1, blur_kernel_, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
  }

  void applyDepthNoise(cv::Mat& depth) {
    const cv::Rect gw = noiseWindow(), uw = noiseWindow();
    const float k = static_cast<float>(scn_.depth_noise_k);
    const float frac = static_cast<float>(scn_.depth_invalid_fraction);
    const float max_range = static_cast<float>(scn_.depth_max_range_m);
    for (int y = 0; y < depth.rows; ++y)
      depthNoiseRow(depth.ptr<float>(y), depth_gauss_.ptr<float>(gw.y + y) + gw.x,
                    depth_uniform_.ptr<float>(uw.y + y) + uw.x, depth.cols, k, frac, max_range);
  }

  sim::Scenario scn_;
  safeland::CameraIntrinsics intrinsics_;
  bool lens_ = false;  ///< a lens model or calibration: render wider, then remap (setupLens)
  double render_fx_px_ = 0.0, render_cx_px_ = 0.0, render_cy_px_ = 0.0;
  int render_width_px_ = 0, render_height_px_ = 0;
  cv::Mat map_x_, map_y_;  ///< output pixel -> wider-pinhole pixel (CV_32FC1)
  cv::Mat render_image_, render_depth_, render_free_;
  int width_px_ = 1280;
  int height_px_ = 720;
  std::uint32_t seed_ = 0;
  sim::GroundMosaic mosaic_;
  sim::PrismPainter painter_;
  std::vector<sim::PrismInstance> statics_;
  std::vector<sim::PrismInstance> moving_;
  std::vector<sim::ObjectPose> poses_;
  std::vector<const sim::PrismInstance*> order_;
  std::vector<cv::Rect> boxes_;
  cv::Mat depth_gauss_, depth_uniform_, noise_pos_, noise_neg_, blur_kernel_;
  std::mt19937 rng_;
  std::int64_t sequence_ = 0;
  Vec3 position_;
  Vec3 velocity_;
  bool have_decision_ = false;
  safeland::Decision decision_;
  bool touched_down_ = false;
  bool touchdown_free_ = false;
  double touchdown_time_s_ = 0.0;
};

}  // namespace

SAFELAND_PLUGIN(SimSceneSource)
