#include "synthetic_scene.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>

namespace safeland::motion::synth {

namespace {

cv::Mat proceduralTexture(const SceneConfig& cfg, cv::RNG& rng) {
  const int tw = static_cast<int>(std::ceil((cfg.ground_max_m.x - cfg.ground_min_m.x) / cfg.texture_m_per_px));
  const int th = static_cast<int>(std::ceil((cfg.ground_max_m.y - cfg.ground_min_m.y) / cfg.texture_m_per_px));
  cv::Mat acc(th, tw, CV_32FC3, cv::Scalar(110, 120, 100));
  cv::Mat small, big;
  // Multi-octave value noise: coarse patches (fields, shadows) plus fine grain (grass, gravel).
  const double cells_m[] = {8.0, 2.0, 0.6, 0.2};
  const double amplitude[] = {40.0, 30.0, 25.0, 18.0};
  for (int o = 0; o < 4; ++o) {
    const int sw = std::max(2, static_cast<int>(tw * cfg.texture_m_per_px / cells_m[o]));
    const int sh = std::max(2, static_cast<int>(th * cfg.texture_m_per_px / cells_m[o]));
    small.create(sh, sw, CV_32FC3);
    rng.fill(small, cv::RNG::UNIFORM, cv::Scalar::all(-1.0), cv::Scalar::all(1.0));
    cv::resize(small, big, acc.size(), 0, 0, cv::INTER_CUBIC);
    acc += big * (amplitude[o] * cfg.texture_contrast);
  }
  cv::Mat tex;
  acc.convertTo(tex, CV_8UC3);
  // Static things that must never be reported as moving: parked cars and paths.
  for (int i = 0; i < cfg.parked_cars; ++i) {
    const double cx = rng.uniform(0.0, static_cast<double>(tw));
    const double cy = rng.uniform(0.0, static_cast<double>(th));
    const double len = 4.5 / cfg.texture_m_per_px, wid = 1.8 / cfg.texture_m_per_px;
    const cv::RotatedRect rr(cv::Point2f(static_cast<float>(cx), static_cast<float>(cy)),
                             cv::Size2f(static_cast<float>(len), static_cast<float>(wid)),
                             static_cast<float>(rng.uniform(0.0, 180.0)));
    cv::Point2f pts[4];
    rr.points(pts);
    std::vector<cv::Point> poly(4);
    for (int k = 0; k < 4; ++k) poly[k] = cv::Point(cvRound(pts[k].x), cvRound(pts[k].y));
    const cv::Scalar color = (i % 3 == 0) ? cv::Scalar(230, 230, 235) : (i % 3 == 1) ? cv::Scalar(30, 30, 35)
                                                                                     : cv::Scalar(40, 40, 190);
    cv::fillConvexPoly(tex, poly, color, cv::LINE_AA);
  }
  return tex;
}

}  // namespace

Scene::Scene(const SceneConfig& config) : cfg_(config), rng_(config.seed) {
  texture_m_per_px_ = cfg_.texture_m_per_px;
  texture_ = proceduralTexture(cfg_, rng_);
}

void Scene::setTexture(const cv::Mat& texture_bgr, double m_per_px) {
  texture_ = texture_bgr.clone();
  texture_m_per_px_ = m_per_px;
}

CameraIntrinsics Scene::intrinsics() const { return makeIntrinsics(cfg_.width_px, cfg_.height_px, cfg_.fx_px); }

VehicleState Scene::vehicleAt(double t_s) const {
  VehicleState v;
  v.valid = cfg_.report_vehicle_state;
  v.position_m = {cfg_.drone_start_m.x + cfg_.drone_velocity_mps.x * t_s,
                  cfg_.drone_start_m.y + cfg_.drone_velocity_mps.y * t_s, altitudeAt(t_s)};
  v.velocity_mps = {cfg_.drone_velocity_mps.x, cfg_.drone_velocity_mps.y, cfg_.climb_mps};
  v.yaw_rad = cfg_.yaw_rad + cfg_.yaw_rate_rad_per_s * t_s;
  return v;
}

void Scene::renderGround(double t_s, cv::Mat& image, VehicleState& vehicle, double& altitude_m) {
  vehicle = vehicleAt(t_s);
  VehicleState pose = vehicle;
  pose.valid = true;
  altitude_m = altitudeAt(t_s);
  const CameraModel cam(intrinsics());
  // Image pixel -> texture pixel is affine for a nadir camera over flat ground.
  const Vec2 px[3] = {{0, 0}, {100, 0}, {0, 100}};
  cv::Point2f src[3], dst[3];
  for (int i = 0; i < 3; ++i) {
    const Vec2 g = cam.pixelToGround(px[i], altitude_m, pose);
    src[i] = cv::Point2f(static_cast<float>(px[i].x), static_cast<float>(px[i].y));
    dst[i] = cv::Point2f(static_cast<float>((g.x - cfg_.ground_min_m.x) / texture_m_per_px_ - 0.5),
                         static_cast<float>((g.y - cfg_.ground_min_m.y) / texture_m_per_px_ - 0.5));
  }
  const cv::Mat m = cv::getAffineTransform(src, dst);
  cv::warpAffine(texture_, image, m, cv::Size(cfg_.width_px, cfg_.height_px),
                 cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT);
}

void Scene::drawObject(cv::Mat& image, const Vec2& center_m, double heading_rad, double length_m, double width_m,
                       bool disc, const cv::Scalar& color, double altitude_m, const VehicleState& vehicle) const {
  constexpr int kShift = 8;
  constexpr double kOne = 1 << kShift;
  VehicleState pose = vehicle;
  pose.valid = true;
  const CameraModel cam(intrinsics());
  if (disc) {
    const Vec2 c = cam.groundToPixel(center_m, altitude_m, pose);
    const double r_px = 0.5 * length_m * cfg_.fx_px / altitude_m;
    cv::circle(image, cv::Point(cvRound(c.x * kOne), cvRound(c.y * kOne)), cvRound(r_px * kOne), color, cv::FILLED,
               cv::LINE_AA, kShift);
    return;
  }
  const double ch = std::cos(heading_rad), sh = std::sin(heading_rad);
  const double hl = 0.5 * length_m, hw = 0.5 * width_m;
  const double corners[4][2] = {{hl, hw}, {hl, -hw}, {-hl, -hw}, {-hl, hw}};
  std::vector<cv::Point> poly(4);
  for (int k = 0; k < 4; ++k) {
    const Vec2 g{center_m.x + ch * corners[k][0] - sh * corners[k][1], center_m.y + sh * corners[k][0] + ch * corners[k][1]};
    const Vec2 p = cam.groundToPixel(g, altitude_m, pose);
    poly[k] = cv::Point(cvRound(p.x * kOne), cvRound(p.y * kOne));
  }
  cv::fillConvexPoly(image, poly, color, cv::LINE_AA, kShift);
}

void Scene::addNoise(cv::Mat& image) {
  if (cfg_.noise_sigma <= 0.0) return;
  noise_.create(image.size(), CV_16SC3);
  rng_.fill(noise_, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(cfg_.noise_sigma));
  cv::add(image, noise_, image, cv::noArray(), CV_8UC3);
}

void Scene::render(int index, Frame& frame, GroundTruth& truth) {
  const double t = index / cfg_.fps;
  double altitude_m = 0.0;
  VehicleState vehicle;
  frame.image_bgr = cv::Mat();  // never draw into a buffer a previous frame may still share
  renderGround(t, frame.image_bgr, vehicle, altitude_m);
  const CameraModel cam(intrinsics());
  VehicleState pose = vehicle;
  pose.valid = true;
  truth = GroundTruth();
  truth.valid = true;
  truth.height_m = altitude_m;
  truth.metres_per_px = altitude_m / cfg_.fx_px;
  for (const MovingObject& o : objects_) {
    const Vec2 c{o.start_m.x + o.velocity_mps.x * t, o.start_m.y + o.velocity_mps.y * t};
    const double heading = std::atan2(o.velocity_mps.y, o.velocity_mps.x);
    // The top face of an object of height h is seen from H - h: larger and leaning outwards.
    drawObject(frame.image_bgr, c, heading, o.length_m, o.width_m, o.disc, o.color_bgr, altitude_m - o.height_m, vehicle);
    GroundTruthObject g;
    g.id = o.id;
    g.kind = o.kind;
    g.position_m = c;
    g.velocity_mps = o.velocity_mps;
    g.center_px = cam.groundToPixel(c, altitude_m, pose);
    const Vec2 v_cam = CameraModel::groundToCameraAxes(o.velocity_mps, pose.yaw_rad);
    g.velocity_px_per_s = {v_cam.x * cfg_.fx_px / altitude_m, v_cam.y * cfg_.fx_px / altitude_m};
    const double r_px = 0.5 * std::max(o.length_m, o.width_m) * cfg_.fx_px / altitude_m;
    g.box_px = {g.center_px.x - r_px, g.center_px.y - r_px, 2 * r_px, 2 * r_px};
    g.radius_m = 0.5 * std::max(o.length_m, o.width_m);
    g.moving = std::hypot(o.velocity_mps.x, o.velocity_mps.y) > 0.0;
    truth.objects.push_back(g);
  }
  addNoise(frame.image_bgr);
  frame.depth_m.release();
  if (cfg_.render_depth) {
    frame.depth_m = cv::Mat(cfg_.height_px, cfg_.width_px, CV_32FC1, cv::Scalar(altitude_m));
    for (const MovingObject& o : objects_) {
      const Vec2 c{o.start_m.x + o.velocity_mps.x * t, o.start_m.y + o.velocity_mps.y * t};
      cv::Mat mask = cv::Mat::zeros(frame.depth_m.size(), CV_8UC1);
      drawObject(mask, c, std::atan2(o.velocity_mps.y, o.velocity_mps.x), o.length_m, o.width_m, o.disc, cv::Scalar(255),
                 altitude_m - o.height_m, vehicle);
      frame.depth_m.setTo(altitude_m - o.height_m, mask > 127);
    }
  }
  frame.sequence = index;
  frame.time_s = t;
  frame.intrinsics = intrinsics();
  frame.vehicle = vehicle;
  frame.rangefinder_altitude_m = altitude_m;
}

}  // namespace safeland::motion::synth
