// safeland.filter.undistort: turns a frame from a lens (radtan or fisheye, CameraIntrinsics::
// distortion) into the frame of a virtual nadir pinhole of a chosen horizontal field of view, so
// that stages which assume a pinhole (H / fx metres per pixel) measure right across the image.
// The remap maps are computed once per input camera (cv::initUndistortRectifyMap or
// cv::fisheye::initUndistortRectifyMap) and reused for every frame.
#include <cmath>
#include <optional>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;

bool sameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.fx_px == b.fx_px && a.fy_px == b.fy_px && a.cx_px == b.cx_px && a.cy_px == b.cy_px && a.width_px == b.width_px &&
         a.height_px == b.height_px && a.distortion == b.distortion && a.distortion_coeffs == b.distortion_coeffs;
}

struct UndistortConfig {
  double hfov_deg = 90.0;
  std::optional<int> width_px, height_px;  ///< unset: the input's
};

/// The parameters, one line each (defaults: the members' initial values).
const ParamTable<UndistortConfig>& undistortParams() {
  using C = UndistortConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::hfov_deg, "hfov_deg", "deg", "horizontal field of view of the virtual pinhole").range(1.0, 170.0);
    t.optional(&C::width_px, "width_px", 0, "px", "output width; unset = the input's").range(1, 16384);
    t.optional(&C::height_px, "height_px", 0, "px", "output height; unset = the input's").range(1, 16384);
    return t;
  }();
  return table;
}

class UndistortFilter final : public FrameFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        kKind, "safeland.filter.undistort",
        "lens frame (radtan or fisheye) to a virtual nadir pinhole of a chosen horizontal field of view (image bilinear, "
        "depth nearest); a pinhole frame passes unchanged",
        undistortParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = undistortParams().read(p);
    hfov_rad_ = c_.hfov_deg * M_PI / 180.0;
    reset();
    return Status::ok();
  }

  void reset() override { have_maps_ = false; }

  Status filter(const Frame& in, Frame& out) override {
    if (in.image_bgr.empty()) return Status::invalidInput("undistort: frame has no image");
    if (!in.intrinsics.isValid()) return Status::invalidInput("undistort: invalid camera intrinsics");
    const std::string mismatch = intrinsicsSizeMismatch(in.intrinsics, in.image_bgr.cols, in.image_bgr.rows, "image");
    if (!mismatch.empty()) return Status::invalidInput("undistort: " + mismatch);
    if (!in.intrinsics.isDistorted()) {  // nothing to undo: the same frame, shared pixels
      out = in;
      return Status::ok();
    }
    if (!have_maps_ || !sameCamera(in.intrinsics, lens_)) buildMaps(in.intrinsics);
    cv::Mat image = std::move(out.image_bgr), depth = std::move(out.depth_m);  // this stage's buffers
    out = in;
    cv::remap(in.image_bgr, image, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
    out.image_bgr = image;
    if (in.hasDepth()) {
      // Depth is z along the optical axis: the virtual pinhole shares the axis, so it carries over.
      cv::remap(in.depth_m, depth, map1_, map2_, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                cv::Scalar(std::numeric_limits<double>::quiet_NaN()));
      out.depth_m = depth;
    } else {
      out.depth_m.release();
    }
    out.intrinsics = pinhole_;
    return Status::ok();
  }

 private:
  void buildMaps(const CameraIntrinsics& k) {
    lens_ = k;
    const int w = c_.width_px.value_or(k.width_px), h = c_.height_px.value_or(k.height_px);
    pinhole_ = makeIntrinsics(w, h, 0.5 * (w - 1) / std::tan(0.5 * hfov_rad_));
    const cv::Matx33d K(k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
    const cv::Matx33d P(pinhole_.fx_px, 0, pinhole_.cx_px, 0, pinhole_.fy_px, pinhole_.cy_px, 0, 0, 1);
    const auto& c = k.distortion_coeffs;
    // Float maps (not the 16-bit fixed-point kind) keep sub-pixel positions exact.
    if (k.distortion == DistortionModel::kFisheye)
      cv::fisheye::initUndistortRectifyMap(K, cv::Vec4d(c[0], c[1], c[2], c[3]), cv::Matx33d::eye(), P, cv::Size(w, h), CV_32FC1,
                                           map1_, map2_);
    else
      cv::initUndistortRectifyMap(K, std::vector<double>(c.begin(), c.end()), cv::Matx33d::eye(), P, cv::Size(w, h), CV_32FC1,
                                  map1_, map2_);
    have_maps_ = true;
  }

  double hfov_rad_ = M_PI / 2;
  UndistortConfig c_;
  bool have_maps_ = false;
  CameraIntrinsics lens_, pinhole_;
  cv::Mat map1_, map2_;
};

}  // namespace

SAFELAND_PLUGIN(UndistortFilter)
