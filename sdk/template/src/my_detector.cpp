/// safeland.detector.my_detector: a starter detector. It reports one zone, a disc of a fixed
/// ground diameter right below the camera (the principal point), when it fits in the image.
/// Replace detect() with your method; keep the input checks.
#include <cmath>
#include <string>

#include <safeland/camera_model.hpp>
#include <safeland/plugin.hpp>

namespace {

using safeland::Status;

/// The stage's configuration; each member's initial value is its parameter's default.
struct MyConfig {
  double diameter_m = 5.0;
};

/// Each parameter declared once: name, unit, doc and range, bound to its member (type and default
/// come from the member). describe() returns the schema, configure() reads the struct.
const safeland::ParamTable<MyConfig>& myParams() {
  static const safeland::ParamTable<MyConfig> table = [] {
    safeland::ParamTable<MyConfig> t;
    t.add(&MyConfig::diameter_m, "diameter_m", "m", "ground diameter of the reported zone").range(0.1, 100);
    return t;
  }();
  return table;
}

class MyDetector final : public safeland::DetectorStage {
 public:
  /// Type id, one-line summary, the standard detector ports (in `frame`, out `zones`) and the
  /// parameter schema: the validator checks YAML values against it before configure() is called.
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(safeland::StageKind::kDetector, "safeland.detector.my_detector",
                                              "starter detector: a fixed-size zone right below the camera",
                                              myParams().specs());
  }

  /// Parameters arrive validated, with defaults filled in.
  Status configure(const safeland::Params& params) override {
    config_ = myParams().read(params);
    return Status::ok();
  }

  /// `zones` arrives empty. Bad input is a Status, never an exception or a crash.
  Status detect(const safeland::Frame& frame, safeland::ZoneList& zones) override {
    if (frame.image_bgr.empty()) return Status::invalidInput("frame has no image");
    if (!frame.intrinsics.isValid()) return Status::invalidInput("invalid camera intrinsics");
    const double height_m = frame.altitudeM();
    if (!std::isfinite(height_m) || height_m <= 0.0)
      return Status::invalidInput("no height above ground (range finder or vehicle state)");

    const safeland::CameraModel camera(frame.intrinsics);
    // d_px = D * f_px / H (the paper's Eq. 2, D = d_px * H / f_px, solved for d_px).
    const double diameter_m = config_.diameter_m;
    const double radius_px = 0.5 * diameter_m / camera.metresPerPixel(height_m);
    const safeland::Vec2 centre{frame.intrinsics.cx_px, frame.intrinsics.cy_px};
    const bool fits = centre.x - radius_px >= 0 && centre.y - radius_px >= 0 &&
                      centre.x + radius_px <= frame.intrinsics.width_px - 1 &&
                      centre.y + radius_px <= frame.intrinsics.height_px - 1;
    if (!fits) return Status::ok();  // no zone this frame

    safeland::LandingZone zone;
    zone.id = 1;
    zone.center_px = centre;
    zone.radius_px = radius_px;
    zone.diameter_m = diameter_m;
    zone.area_m2 = M_PI * 0.25 * diameter_m * diameter_m;
    zone.center_ground_m = frame.vehicle.valid ? camera.pixelToGround(centre, height_m, frame.vehicle)
                                               : camera.pixelToCameraGround(centre, height_m);
    zone.score = 1.0;
    zones.push_back(zone);
    return Status::ok();
  }

 private:
  MyConfig config_;
};

}  // namespace

/// Exports the ABI stamp and the registration function; list every stage type of this library.
SAFELAND_PLUGIN(MyDetector)
