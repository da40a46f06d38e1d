/// safeland.detector.texture_zones: an example detector built out of tree against an installed
/// safeland (see docs/writing-a-plugin.md).
///
/// Ground that is safe to land on is often smooth and of a plain colour (lawn, a field, tarmac, a
/// flat roof): low local grey-level variance, and green-ish or grey-ish. Pixels passing both rules
/// form a mask; the distance transform of that mask gives at each pixel the radius of the largest
/// disc of accepted pixels centred there (the image border counts as rejected, so a zone is wholly
/// in view). Zones are picked greedily, largest first, without overlap, and sized in metres as in
/// the paper's Eq. 2: D = d_px * H / f_px (H = height above ground, f_px = fx). Depth is not read.
#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/plugin.hpp>

namespace {

using safeland::Status;

/// The parameters, one line each (defaults: the members' initial values; docs/writing-a-plugin.md).
struct TextureZonesConfig {
  int window_px = 9;
  double max_stddev = 8.0;
  std::string surface = "green_or_grey";
  double grey_max_saturation = 40, green_min_saturation = 40, green_hue_min_deg = 60, green_hue_max_deg = 170;
  double min_diameter_m = 2.0;
  int max_zones = 8;
};

const safeland::ParamTable<TextureZonesConfig>& textureZonesParams() {
  using C = TextureZonesConfig;
  static const safeland::ParamTable<C> table = [] {
    safeland::ParamTable<C> t;
    t.add(&C::window_px, "window_px", "px", "side of the local variance window (even values are rounded up)").range(3, 63);
    t.add(&C::max_stddev, "max_stddev", "grey levels", "largest local grey-level standard deviation of smooth ground").range(0, 128);
    t.add(&C::surface, "surface", "", "colour rule: green, grey, green_or_grey, or any").oneOf({"green", "grey", "green_or_grey", "any"});
    t.add(&C::grey_max_saturation, "grey_max_saturation", "", "HSV saturation (0..255) below which a pixel is grey-ish").range(0, 255);
    t.add(&C::green_min_saturation, "green_min_saturation", "", "HSV saturation (0..255) a green-ish pixel needs").range(0, 255);
    t.add(&C::green_hue_min_deg, "green_hue_min_deg", "deg", "lowest hue of green-ish pixels").range(0, 360);
    t.add(&C::green_hue_max_deg, "green_hue_max_deg", "deg", "highest hue of green-ish pixels").range(0, 360);
    t.add(&C::min_diameter_m, "min_diameter_m", "m", "smallest zone diameter reported").range(0.01, 1000);
    t.add(&C::max_zones, "max_zones", "", "most zones reported per frame, largest first").range(1, 100);
    return t;
  }();
  return table;
}

class TextureZones final : public safeland::DetectorStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(
        safeland::StageKind::kDetector, "safeland.detector.texture_zones",
        "zones of smooth green-ish or grey-ish ground (local variance + colour rule, distance transform)",
        textureZonesParams().specs());
  }

  Status configure(const safeland::Params& p) override {
    const TextureZonesConfig c = textureZonesParams().read(p);
    window_px_ = c.window_px | 1;  // boxFilter wants a centred window
    max_variance_ = c.max_stddev * c.max_stddev;
    surface_ = c.surface;
    grey_max_saturation_ = c.grey_max_saturation;
    green_min_saturation_ = c.green_min_saturation;
    green_hue_min_deg_ = c.green_hue_min_deg;
    green_hue_max_deg_ = c.green_hue_max_deg;
    min_diameter_m_ = c.min_diameter_m;
    max_zones_ = c.max_zones;
    if (green_hue_min_deg_ > green_hue_max_deg_)
      return Status::invalidInput("green_hue_min_deg (" + std::to_string(green_hue_min_deg_) +
                                  ") is above green_hue_max_deg (" + std::to_string(green_hue_max_deg_) + ")");
    return Status::ok();
  }

  Status detect(const safeland::Frame& frame, safeland::ZoneList& zones) override {
    if (Status s = checkFrame(frame); !s.isOk()) return s;
    const double height_m = frame.altitudeM();
    const double m_per_px = height_m / frame.intrinsics.fx_px;  // Eq. 2: D = d_px * H / f_px
    buildMask(frame.image_bgr);
    // The border is rejected so that the distance to it limits a zone too: a zone is wholly in view.
    cv::rectangle(mask_, cv::Rect(0, 0, mask_.cols, mask_.rows), cv::Scalar(0), 1);
    cv::distanceTransform(mask_, dist_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);

    const safeland::CameraModel camera(frame.intrinsics);
    for (int k = 0; k < max_zones_; ++k) {
      double radius_px = 0.0;
      cv::Point best;
      cv::minMaxLoc(dist_, nullptr, &radius_px, nullptr, &best);
      const double diameter_m = 2.0 * radius_px * m_per_px;
      if (radius_px <= 0.0 || diameter_m < min_diameter_m_) break;
      safeland::LandingZone zone;
      zone.id = k + 1;
      zone.center_px = {static_cast<double>(best.x), static_cast<double>(best.y)};
      zone.radius_px = radius_px;
      zone.diameter_m = diameter_m;
      zone.area_m2 = M_PI * 0.25 * diameter_m * diameter_m;
      zone.center_ground_m = frame.vehicle.valid ? camera.pixelToGround(zone.center_px, height_m, frame.vehicle)
                                                 : camera.pixelToCameraGround(zone.center_px, height_m);
      zone.score = diameter_m;
      zones.push_back(zone);
      excludeDisc(best, radius_px);
    }
    return Status::ok();
  }

 private:
  Status checkFrame(const safeland::Frame& frame) const {
    const cv::Mat& image = frame.image_bgr;
    if (image.empty()) return Status::invalidInput("frame has no image");
    if (image.type() != CV_8UC3) return Status::invalidInput("image is not 8-bit BGR (CV_8UC3)");
    if (!frame.intrinsics.isValid()) return Status::invalidInput("invalid camera intrinsics (fx, fy and size must be positive)");
    if (frame.intrinsics.width_px != image.cols || frame.intrinsics.height_px != image.rows)
      return Status::invalidInput("intrinsics are for " + std::to_string(frame.intrinsics.width_px) + "x" +
                                  std::to_string(frame.intrinsics.height_px) + " px but the image is " +
                                  std::to_string(image.cols) + "x" + std::to_string(image.rows));
    const double height_m = frame.altitudeM();
    if (!std::isfinite(height_m) || height_m <= 0.0)
      return Status::invalidInput("no height above ground (no range-finder reading and no valid vehicle state)");
    if (image.cols < window_px_ || image.rows < window_px_)
      return Status::invalidInput("image is smaller than the variance window");
    return Status::ok();
  }

  /// mask_ = 255 where the local variance is low and the colour rule holds.
  void buildMask(const cv::Mat& bgr) {
    cv::cvtColor(bgr, grey_, cv::COLOR_BGR2GRAY);
    grey_.convertTo(grey_f_, CV_32F);
    const cv::Size window(window_px_, window_px_);
    cv::boxFilter(grey_f_, mean_, CV_32F, window, cv::Point(-1, -1), true, cv::BORDER_REFLECT);
    cv::multiply(grey_f_, grey_f_, square_);
    cv::boxFilter(square_, mean_square_, CV_32F, window, cv::Point(-1, -1), true, cv::BORDER_REFLECT);
    cv::multiply(mean_, mean_, square_);
    cv::subtract(mean_square_, square_, mean_square_);  // variance = E[x^2] - E[x]^2
    cv::compare(mean_square_, max_variance_, mask_, cv::CMP_LE);
    if (surface_ == "any") return;

    cv::cvtColor(bgr, hsv_, cv::COLOR_BGR2HSV);  // H in 0..180 (degrees / 2), S and V in 0..255
    if (surface_ == "green" || surface_ == "green_or_grey") {
      cv::inRange(hsv_, cv::Scalar(green_hue_min_deg_ / 2.0, green_min_saturation_, 0),
                  cv::Scalar(green_hue_max_deg_ / 2.0, 255, 255), colour_);
    } else {
      colour_.create(hsv_.size(), CV_8UC1);
      colour_.setTo(0);
    }
    if (surface_ == "grey" || surface_ == "green_or_grey") {
      cv::inRange(hsv_, cv::Scalar(0, 0, 0), cv::Scalar(180, grey_max_saturation_, 255), grey_colour_);
      cv::bitwise_or(colour_, grey_colour_, colour_);
    }
    cv::bitwise_and(mask_, colour_, mask_);
  }

  /// After choosing the disc (c, r), another disc centred at p may grow only to |p - c| - r.
  /// Only pixels closer than 2r can change: their distance is at most the current maximum r.
  void excludeDisc(cv::Point c, double r) {
    const int reach = static_cast<int>(std::ceil(2.0 * r)) + 1;
    const int y0 = std::max(0, c.y - reach), y1 = std::min(dist_.rows - 1, c.y + reach);
    const int x0 = std::max(0, c.x - reach), x1 = std::min(dist_.cols - 1, c.x + reach);
    for (int y = y0; y <= y1; ++y) {
      float* row = dist_.ptr<float>(y);
      const double dy = y - c.y;
      for (int x = x0; x <= x1; ++x) {
        const double dx = x - c.x;
        const double room = std::sqrt(dx * dx + dy * dy) - r;
        row[x] = static_cast<float>(std::max(0.0, std::min(static_cast<double>(row[x]), room)));
      }
    }
  }

  int window_px_ = 9;
  double max_variance_ = 64.0;
  std::string surface_ = "green_or_grey";
  double grey_max_saturation_ = 40.0;
  double green_min_saturation_ = 40.0;
  double green_hue_min_deg_ = 60.0;
  double green_hue_max_deg_ = 170.0;
  double min_diameter_m_ = 2.0;
  int max_zones_ = 8;
  // Per-frame buffers, reused.
  cv::Mat grey_, grey_f_, mean_, square_, mean_square_, hsv_, colour_, grey_colour_, mask_, dist_;
};

}  // namespace

SAFELAND_PLUGIN(TextureZones)
