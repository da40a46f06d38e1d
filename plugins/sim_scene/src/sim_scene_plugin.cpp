/// safeland.source.sim_scene: skeleton (parameter schema final; rendering in progress).
#include <cmath>

#include <opencv2/core.hpp>

#include <safeland/plugin.hpp>

namespace {

using safeland::ParamSpec;

std::vector<ParamSpec> simParams() {
  return {
      ParamSpec::path("scenario", "", "scenario YAML; empty = built-in default scene; 'random' = random scene"),
      ParamSpec::integer("random_seed", -1, "", ">= 0: generate a random dynamic scene from this seed").atLeast(-1),
      ParamSpec::integer("seed", -1, "", "noise/texture seed; -1 = scenario's seed").atLeast(-1),
      ParamSpec::text("set", "", "';'-separated scenario overrides key.path=yaml_value"),
      ParamSpec::path("data_dir", "", "substituted for ${data_dir}; empty = $SAFELAND_DATA_DIR or ../shared/data"),
      ParamSpec::integer("width_px", -1, "px", "image width; -1 = scenario (1280)").range(-1, 8192),
      ParamSpec::integer("height_px", -1, "px", "image height; -1 = scenario (720)").range(-1, 8192),
      ParamSpec::real("fx_px", -1, "px", "focal length fx = fy; -1 = scenario (1000)").atLeast(-1),
      ParamSpec::real("fps", -1, "Hz", "frame and simulation rate; -1 = scenario (30)").range(-1, 1000),
      ParamSpec::real("render_scale", 1.0, "", "scales width, height and fx").range(0.05, 4.0),
      ParamSpec::real("start_height_m", -1, "m", "start height; -1 = scenario").atLeast(-1),
      ParamSpec::real("max_duration_s", -1, "s", "end of stream after this time; -1 = scenario (300)").atLeast(-1),
      ParamSpec::real("stop_after_landed_s", -1, "s", "end of stream this long after touchdown; -1 = scenario (1)").atLeast(-1),
      ParamSpec::text("control", "", "auto | feedback | script; empty = scenario (auto)").oneOf({"", "auto", "feedback", "script"}),
      ParamSpec::real("max_horizontal_speed_mps", -1, "m/s", "horizontal speed limit; -1 = scenario (5)").atLeast(-1),
      ParamSpec::real("max_vertical_speed_mps", -1, "m/s", "vertical speed limit; -1 = scenario (2)").atLeast(-1),
      ParamSpec::real("max_accel_mps2", -1, "m/s^2", "acceleration limit; -1 = scenario (3)").atLeast(-1),
      ParamSpec::real("drone_radius_m", -1, "m", "touchdown footprint radius; -1 = scenario (0.5)").atLeast(-1),
      ParamSpec::integer("depth", -1, "", "depth image: 1 on, 0 off, -1 = scenario (on)").range(-1, 1),
      ParamSpec::real("depth_noise_k", -1, "1/m", "depth noise sigma = k z^2; -1 = scenario (0.001)").atLeast(-1),
      ParamSpec::real("depth_invalid_fraction", -1, "", "fraction of NaN depth pixels; -1 = scenario (0)").range(-1, 1),
      ParamSpec::real("depth_max_range_m", -1, "m", "depth beyond is NaN; -1 = scenario (40)").atLeast(-1),
      ParamSpec::real("rangefinder_noise_m", -1, "m", "range finder noise sigma; -1 = scenario (0.02)").atLeast(-1),
      ParamSpec::real("rangefinder_dropout_probability", -1, "", "probability of no reading; -1 = scenario (0)").range(-1, 1),
      ParamSpec::real("image_noise_sigma", -1, "DN", "image noise sigma; -1 = scenario (2)").atLeast(-1),
      ParamSpec::integer("motion_blur", -1, "", "motion blur: 1 on, 0 off, -1 = scenario (off)").range(-1, 1),
      ParamSpec::real("exposure_s", -1, "s", "exposure for motion blur; -1 = scenario (0.01)").atLeast(-1),
      ParamSpec::real("ground_m_per_px", -1, "m/px", "ground mosaic resolution; -1 = scenario (0.02)").atLeast(-1),
  };
}

/// Scene simulator source (skeleton: flat grey ground, hover).
class SimSceneSource final : public safeland::SourceStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(safeland::StageKind::kSource, "safeland.source.sim_scene",
                                              "scene simulator: nadir camera, depth, range finder, exact ground truth",
                                              simParams());
  }
  safeland::Status configure(const safeland::Params& p) override {
    const double scale = p.getDouble("render_scale");
    width_px_ = static_cast<int>(std::lround((p.getInt("width_px") > 0 ? p.getInt("width_px") : 1280) * scale));
    height_px_ = static_cast<int>(std::lround((p.getInt("height_px") > 0 ? p.getInt("height_px") : 720) * scale));
    fx_px_ = (p.getDouble("fx_px") > 0 ? p.getDouble("fx_px") : 1000.0) * scale;
    fps_ = p.getDouble("fps") > 0 ? p.getDouble("fps") : 30.0;
    height_m_ = p.getDouble("start_height_m") >= 0 ? p.getDouble("start_height_m") : 20.0;
    return safeland::Status::ok();
  }
  safeland::Status read(safeland::Frame& frame, safeland::GroundTruth& truth) override {
    frame.sequence = sequence_;
    frame.time_s = static_cast<double>(sequence_) / fps_;
    ++sequence_;
    frame.image_bgr.create(height_px_, width_px_, CV_8UC3);
    frame.image_bgr.setTo(cv::Scalar(60, 110, 70));
    frame.depth_m.create(height_px_, width_px_, CV_32FC1);
    frame.depth_m.setTo(height_m_);
    frame.rangefinder_altitude_m = height_m_;
    frame.intrinsics = {fx_px_, fx_px_, (width_px_ - 1) / 2.0, (height_px_ - 1) / 2.0, width_px_, height_px_};
    frame.vehicle.valid = true;
    frame.vehicle.position_m = {0.0, 0.0, height_m_};
    truth.valid = true;
    truth.height_m = height_m_;
    truth.metres_per_px = height_m_ / fx_px_;
    truth.free_mask.create(height_px_, width_px_, CV_8UC1);
    truth.free_mask.setTo(255);
    return safeland::Status::ok();
  }

 private:
  int width_px_ = 1280;
  int height_px_ = 720;
  double fx_px_ = 1000.0;
  double fps_ = 30.0;
  double height_m_ = 20.0;
  std::int64_t sequence_ = 0;
};

}  // namespace

SAFELAND_PLUGIN(SimSceneSource)
