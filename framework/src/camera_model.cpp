// The camera model: pixel <-> ray <-> ground for a nadir camera, with OpenCV's lens models, and
// the calibration file readers.
#include "safeland/camera_model.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <yaml-cpp/yaml.h>

#include "safeland/input_files.hpp"

namespace safeland {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Undistortion is iterative in OpenCV; these criteria make it converge to well below 1e-6 px for
// every lens the tests cover (OpenCV's default, 5 iterations, leaves up to ~0.1 px at the corners).
const cv::TermCriteria kUndistortCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12);

cv::Matx33d cameraMatrix(const CameraIntrinsics& k) {
  return {k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0};
}

cv::Mat distCoeffs(const CameraIntrinsics& k) {
  if (k.distortion == DistortionModel::kFisheye)
    return (cv::Mat_<double>(1, 4) << k.distortion_coeffs[0], k.distortion_coeffs[1], k.distortion_coeffs[2],
            k.distortion_coeffs[3]);
  return (cv::Mat_<double>(1, 5) << k.distortion_coeffs[0], k.distortion_coeffs[1], k.distortion_coeffs[2],
          k.distortion_coeffs[3], k.distortion_coeffs[4]);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// Coefficients of `model` from a list of numbers: radtan takes k1 k2 p1 p2 [k3] (more terms only
/// when they are zero), fisheye exactly k1..k4 (more only when zero). Empty on success.
std::string setCoefficients(DistortionModel model, const std::vector<double>& c, CameraIntrinsics& k) {
  const size_t used = model == DistortionModel::kFisheye ? 4 : (model == DistortionModel::kRadTan ? 5 : 0);
  if (model == DistortionModel::kFisheye && c.size() < 4 && !c.empty())
    return "the fisheye model needs 4 coefficients (k1, k2, k3, k4), got " + std::to_string(c.size());
  if (model == DistortionModel::kRadTan && c.size() < 4 && !c.empty())
    return "the radtan model needs 4 or 5 coefficients (k1, k2, p1, p2[, k3]), got " + std::to_string(c.size());
  for (size_t i = used; i < c.size(); ++i)
    if (c[i] != 0.0)
      return "coefficient " + std::to_string(i + 1) + " of " + std::to_string(c.size()) + " is " + std::to_string(c[i]) +
             ", but the " + toString(model) + " model uses only " + std::to_string(used) +
             " (the rational and thin-prism terms are not supported)";
  for (double v : c)
    if (!std::isfinite(v)) return "a coefficient is not a finite number";
  k.distortion = model;
  k.distortion_coeffs = {};
  for (size_t i = 0; i < std::min(used, c.size()); ++i) k.distortion_coeffs[i] = c[i];
  return {};
}

std::string sizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

/// Intrinsics `cal` (calibrated at its own size) for an image of `k`'s size.
Status scaleTo(const std::string& who, const CameraIntrinsics& cal, CameraIntrinsics& k) {
  if (k.width_px <= 0 || k.height_px <= 0 || (cal.width_px == k.width_px && cal.height_px == k.height_px)) {
    k = cal;
    return Status::ok();
  }
  if (static_cast<long long>(cal.width_px) * k.height_px != static_cast<long long>(cal.height_px) * k.width_px)
    return Status::invalidInput(who + ": the calibration is for " + sizeText(cal.width_px, cal.height_px) +
                                " but the images are " + sizeText(k.width_px, k.height_px) + " (another aspect ratio)");
  const double s = static_cast<double>(k.width_px) / cal.width_px;
  const int w = k.width_px, h = k.height_px;
  k = cal;
  k.width_px = w;
  k.height_px = h;
  k.fx_px = cal.fx_px * s;
  k.fy_px = cal.fy_px * s;
  k.cx_px = (cal.cx_px + 0.5) * s - 0.5;  // pixel centres: (0,0) is the top-left pixel's centre
  k.cy_px = (cal.cy_px + 0.5) * s - 0.5;
  return Status::ok();
}

Status checkMatrix(const std::string& where, const std::vector<double>& m, CameraIntrinsics& k) {
  if (m.size() != 9) return Status::invalidInput(where + " must hold 9 numbers (3x3), it holds " + std::to_string(m.size()));
  if (!(m[0] > 0) || !(m[4] > 0) || !std::isfinite(m[2]) || !std::isfinite(m[5]))
    return Status::invalidInput(where + " needs fx > 0, fy > 0 and a finite principal point");
  if (m[1] != 0.0) return Status::invalidInput(where + " has a skew term (" + std::to_string(m[1]) + "), which is not supported");
  k.fx_px = m[0];
  k.fy_px = m[4];
  k.cx_px = m[2];
  k.cy_px = m[5];
  return Status::ok();
}

Status loadOpenCvFile(const std::string& path, CameraIntrinsics& out) {
  const std::string who = path;
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML))
      return Status::invalidInput(who + ": OpenCV cannot open it as a FileStorage YAML file");
  } catch (const cv::Exception& e) {
    return Status::invalidInput(who + ": not a valid OpenCV YAML file: " + e.msg);
  }
  CameraIntrinsics k;
  try {
    for (const char* key : {"image_width", "image_height", "camera_matrix", "distortion_coefficients"})
      if (fs[key].empty()) return Status::invalidInput(who + ": missing field '" + key + "'");
    if (!fs["image_width"].isInt() || !fs["image_height"].isInt())
      return Status::invalidInput(who + ": fields 'image_width' and 'image_height' must be integers");
    k.width_px = static_cast<int>(fs["image_width"]);
    k.height_px = static_cast<int>(fs["image_height"]);
    if (k.width_px <= 0 || k.height_px <= 0)
      return Status::invalidInput(who + ": image_width and image_height must be positive, got " + sizeText(k.width_px, k.height_px));
    cv::Mat K, D;
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> D;
    if (K.empty() || K.rows != 3 || K.cols != 3)
      return Status::invalidInput(who + ": field 'camera_matrix' must be a 3x3 !!opencv-matrix");
    K.convertTo(K, CV_64F);
    if (Status s = checkMatrix(who + ": field 'camera_matrix'", std::vector<double>(K.begin<double>(), K.end<double>()), k);
        !s.isOk())
      return s;
    if (D.empty() || (D.rows != 1 && D.cols != 1))
      return Status::invalidInput(who + ": field 'distortion_coefficients' must be a 1xN or Nx1 !!opencv-matrix");
    D.convertTo(D, CV_64F);
    DistortionModel model = DistortionModel::kRadTan;
    if (!fs["distortion_model"].empty()) {
      const std::string name = fs["distortion_model"].isString() ? static_cast<std::string>(fs["distortion_model"]) : "";
      if (!distortionModelFromName(name, model))
        return Status::invalidInput(who + ": field 'distortion_model' is '" + name +
                                    "'; expected none, radtan (plumb_bob) or fisheye (equidistant)");
    }
    const std::vector<double> c(D.begin<double>(), D.end<double>());
    if (std::string e = setCoefficients(model, c, k); !e.empty())
      return Status::invalidInput(who + ": field 'distortion_coefficients': " + e);
  } catch (const cv::Exception& e) {
    return Status::invalidInput(who + ": cannot read a field: " + e.msg);
  }
  out = k;
  return Status::ok();
}

std::string line(const YAML::Node& n) { return ":" + std::to_string(n.Mark().line + 1); }

Status loadRosFile(const std::string& path, const std::string& text, CameraIntrinsics& out) {
  YAML::Node doc;
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Status::invalidInput(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  const std::string hint =
      " (an OpenCV calibration file must begin with the line %YAML:1.0; a ROS camera_info file has camera_matrix: {rows, cols, data})";
  if (!doc.IsMap()) return Status::invalidInput(path + ": not a camera calibration file: no YAML map at the top" + hint);
  CameraIntrinsics k;
  try {
    for (const char* key : {"image_width", "image_height", "camera_matrix", "distortion_model", "distortion_coefficients"})
      if (!doc[key]) return Status::invalidInput(path + ": missing field '" + key + "'" + hint);
    k.width_px = doc["image_width"].as<int>();
    k.height_px = doc["image_height"].as<int>();
    if (k.width_px <= 0 || k.height_px <= 0)
      return Status::invalidInput(path + line(doc["image_width"]) + ": image_width and image_height must be positive, got " +
                                  sizeText(k.width_px, k.height_px));
    const YAML::Node cm = doc["camera_matrix"];
    if (!cm.IsMap() || !cm["data"] || !cm["data"].IsSequence())
      return Status::invalidInput(path + line(cm) + ": missing field 'camera_matrix.data' (a list of 9 numbers)" + hint);
    if (Status s = checkMatrix(path + line(cm["data"]) + ": field 'camera_matrix.data'", cm["data"].as<std::vector<double>>(), k);
        !s.isOk())
      return s;
    const std::string name = doc["distortion_model"].as<std::string>();
    DistortionModel model;
    if (name == "rational_polynomial" || !distortionModelFromName(name, model))
      return Status::invalidInput(path + line(doc["distortion_model"]) + ": field 'distortion_model' is '" + name +
                                  "'; supported: plumb_bob (radtan), equidistant (fisheye), none");
    const YAML::Node dc = doc["distortion_coefficients"];
    if (!dc.IsMap() || !dc["data"] || !dc["data"].IsSequence())
      return Status::invalidInput(path + line(dc) + ": missing field 'distortion_coefficients.data' (a list of numbers)");
    if (std::string e = setCoefficients(model, dc["data"].as<std::vector<double>>(), k); !e.empty())
      return Status::invalidInput(path + line(dc["data"]) + ": field 'distortion_coefficients.data': " + e);
  } catch (const YAML::Exception& e) {
    return Status::invalidInput(path + ":" + std::to_string(e.mark.line + 1) + ": a calibration field has the wrong type: " + e.msg);
  }
  out = k;
  return Status::ok();
}

}  // namespace

// ---- pixels and rays ----

Vec2 CameraModel::pixelToRay(Vec2 pixel) const {
  if (!k_.isDistorted()) return {(pixel.x - k_.cx_px) / k_.fx_px, (pixel.y - k_.cy_px) / k_.fy_px};
  return pixelsToRays({pixel})[0];
}

Vec2 CameraModel::rayToPixel(Vec2 ray) const {
  if (!k_.isDistorted()) return {ray.x * k_.fx_px + k_.cx_px, ray.y * k_.fy_px + k_.cy_px};
  return raysToPixels({ray})[0];
}

std::vector<Vec2> CameraModel::pixelsToRays(const std::vector<Vec2>& pixels) const {
  std::vector<Vec2> out(pixels.size());
  if (pixels.empty()) return out;
  if (!k_.isDistorted()) {
    for (size_t i = 0; i < pixels.size(); ++i)
      out[i] = {(pixels[i].x - k_.cx_px) / k_.fx_px, (pixels[i].y - k_.cy_px) / k_.fy_px};
    return out;
  }
  std::vector<cv::Point2d> src(pixels.size()), dst;
  for (size_t i = 0; i < pixels.size(); ++i) src[i] = {pixels[i].x, pixels[i].y};
  if (k_.distortion == DistortionModel::kFisheye)
    cv::fisheye::undistortPoints(src, dst, cameraMatrix(k_), distCoeffs(k_), cv::noArray(), cv::noArray(), kUndistortCriteria);
  else
    cv::undistortPoints(src, dst, cameraMatrix(k_), distCoeffs(k_), cv::noArray(), cv::noArray(), kUndistortCriteria);
  for (size_t i = 0; i < pixels.size(); ++i) {
    // OpenCV marks a fisheye point it cannot undistort with -1e6; a ray that came out pointing away
    // from its pixel's direction is past 90 degrees (behind the image plane): neither is a ray.
    // cv::fisheye::undistortPoints also clamps theta_d to pi/2, so a pixel beyond it has no exact ray.
    const double du = (src[i].x - k_.cx_px) / k_.fx_px, dv = (src[i].y - k_.cy_px) / k_.fy_px;
    const bool flipped = dst[i].x * du + dst[i].y * dv < 0.0;
    const bool clamped = k_.distortion == DistortionModel::kFisheye && std::hypot(du, dv) >= M_PI / 2;
    const bool ok = std::isfinite(dst[i].x) && std::isfinite(dst[i].y) && dst[i].x > -1e5 && !flipped && !clamped;
    out[i] = ok ? Vec2{dst[i].x, dst[i].y} : Vec2{kNaN, kNaN};
  }
  return out;
}

std::vector<Vec2> CameraModel::raysToPixels(const std::vector<Vec2>& rays) const {
  std::vector<Vec2> out(rays.size());
  if (rays.empty()) return out;
  if (!k_.isDistorted()) {
    for (size_t i = 0; i < rays.size(); ++i) out[i] = {rays[i].x * k_.fx_px + k_.cx_px, rays[i].y * k_.fy_px + k_.cy_px};
    return out;
  }
  std::vector<cv::Point2d> dst;
  if (k_.distortion == DistortionModel::kFisheye) {
    std::vector<cv::Point2d> src(rays.size());
    for (size_t i = 0; i < rays.size(); ++i) src[i] = {rays[i].x, rays[i].y};
    cv::fisheye::distortPoints(src, dst, cameraMatrix(k_), distCoeffs(k_));
  } else {
    std::vector<cv::Point3d> src(rays.size());
    for (size_t i = 0; i < rays.size(); ++i) src[i] = {rays[i].x, rays[i].y, 1.0};
    cv::projectPoints(src, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cameraMatrix(k_), distCoeffs(k_), dst);
  }
  for (size_t i = 0; i < rays.size(); ++i) out[i] = {dst[i].x, dst[i].y};
  return out;
}

// ---- ground ----

Vec2 CameraModel::pixelToCameraGround(Vec2 pixel, double height_m) const {
  if (!k_.isDistorted())
    return {(pixel.x - k_.cx_px) * height_m / k_.fx_px, (pixel.y - k_.cy_px) * height_m / k_.fy_px};
  const Vec2 r = pixelToRay(pixel);
  return {r.x * height_m, r.y * height_m};
}

Vec2 CameraModel::cameraGroundToPixel(Vec2 offset_m, double height_m) const {
  if (!k_.isDistorted())
    return {offset_m.x * k_.fx_px / height_m + k_.cx_px, offset_m.y * k_.fy_px / height_m + k_.cy_px};
  return rayToPixel({offset_m.x / height_m, offset_m.y / height_m});
}

Vec2 CameraModel::cameraToGroundAxes(Vec2 v, double yaw_rad) {
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}

Vec2 CameraModel::groundToCameraAxes(Vec2 v, double yaw_rad) {
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  return {c * v.x + s * v.y, -s * v.x + c * v.y};
}

Vec2 CameraModel::pixelToGround(Vec2 pixel, double height_m, const VehicleState& vehicle) const {
  const Vec2 offset = cameraToGroundAxes(pixelToCameraGround(pixel, height_m), vehicle.yaw_rad);
  return {vehicle.position_m.x + offset.x, vehicle.position_m.y + offset.y};
}

Vec2 CameraModel::groundToPixel(Vec2 ground_m, double height_m, const VehicleState& vehicle) const {
  const Vec2 offset = groundToCameraAxes({ground_m.x - vehicle.position_m.x, ground_m.y - vehicle.position_m.y},
                                         vehicle.yaw_rad);
  return cameraGroundToPixel(offset, height_m);
}

double CameraModel::flatGroundRayLengthM(Vec2 pixel, double height_m) const {
  if (!k_.isDistorted()) {
    const double x = (pixel.x - k_.cx_px) / k_.fx_px;
    const double y = (pixel.y - k_.cy_px) / k_.fy_px;
    return height_m * std::sqrt(1.0 + x * x + y * y);  // H / cos(theta)
  }
  const Vec2 r = pixelToRay(pixel);
  return height_m * std::sqrt(1.0 + r.x * r.x + r.y * r.y);
}

CameraIntrinsics makeIntrinsics(int width_px, int height_px, double fx_px) {
  CameraIntrinsics k;
  k.fx_px = fx_px;
  k.fy_px = fx_px;
  k.cx_px = (width_px - 1) / 2.0;
  k.cy_px = (height_px - 1) / 2.0;
  k.width_px = width_px;
  k.height_px = height_px;
  return k;
}

// ---- names and calibration files ----

bool distortionModelFromName(const std::string& name, DistortionModel& model) {
  const std::string n = lower(name);
  if (n == "none" || n == "pinhole") model = DistortionModel::kNone;
  else if (n == "radtan" || n == "plumb_bob") model = DistortionModel::kRadTan;
  else if (n == "fisheye" || n == "equidistant" || n == "kannala_brandt") model = DistortionModel::kFisheye;
  else return false;
  return true;
}

const char* toString(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone: return "none";
    case DistortionModel::kRadTan: return "radtan";
    case DistortionModel::kFisheye: return "fisheye";
  }
  return "none";
}

Status loadCameraCalibration(const std::string& path, CameraIntrinsics& out) {
  std::string text;
  if (Status s = readRegularFile(path, kMaxCalibrationFileBytes, "calibration file", text); !s.isOk()) return s;
  // OpenCV writes "%YAML:1.0", which yaml-cpp refuses; only cv::FileStorage reads those files.
  if (text.rfind("%YAML:", 0) == 0) return loadOpenCvFile(path, out);
  return loadRosFile(path, text, out);
}

Status scaleCalibration(const std::string& who, const CameraIntrinsics& calibration, int cols, int rows,
                        CameraIntrinsics& out) {
  CameraIntrinsics k;
  k.width_px = cols;
  k.height_px = rows;
  if (cols <= 0 || rows <= 0) return Status::invalidInput(who + ": no image size to scale the calibration to");
  if (Status s = scaleTo(who, calibration, k); !s.isOk()) return s;
  out = k;
  return Status::ok();
}

Status applyCameraParams(const std::string& who, const std::string& model_name, const std::string& coeffs_text,
                         const std::string& calibration_file, CameraIntrinsics& k) {
  if (!calibration_file.empty()) {
    if (!model_name.empty() || !coeffs_text.empty())
      return Status::invalidInput(who + ": give either 'calibration_file' or 'distortion_model'/'distortion_coeffs', not both");
    CameraIntrinsics cal;
    if (Status s = loadCameraCalibration(calibration_file, cal); !s.isOk())
      return Status::invalidInput(who + ": parameter 'calibration_file': " + s.message());
    return scaleTo(who + ": parameter 'calibration_file' " + calibration_file, cal, k);
  }
  if (model_name.empty() && coeffs_text.empty()) return Status::ok();
  DistortionModel model = k.distortion;
  if (!model_name.empty() && !distortionModelFromName(model_name, model))
    return Status::invalidInput(who + ": parameter 'distortion_model' is '" + model_name +
                                "'; expected none, radtan or fisheye");
  std::vector<double> c;
  std::string t = coeffs_text;
  for (char& ch : t)
    if (ch == ',' || ch == '[' || ch == ']' || ch == ';') ch = ' ';
  std::istringstream in(t);
  std::string word;
  while (in >> word) {
    char* end = nullptr;
    const double v = std::strtod(word.c_str(), &end);
    if (end == word.c_str() || *end != '\0' || !std::isfinite(v))
      return Status::invalidInput(who + ": parameter 'distortion_coeffs': '" + word + "' is not a number");
    c.push_back(v);
  }
  if (model == DistortionModel::kNone && !c.empty())
    return Status::invalidInput(who + ": parameter 'distortion_coeffs' is set but 'distortion_model' is none");
  if (std::string e = setCoefficients(model, c, k); !e.empty())
    return Status::invalidInput(who + ": parameter 'distortion_coeffs': " + e);
  return Status::ok();
}

}  // namespace safeland
