#pragma once
/// Scenario description of the scene simulator: parsed from YAML (configs/scenarios/*.yaml) or
/// generated from a seed. Plain data; geometry in ground-frame metres (see README.md).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::sim {

/// Ground materials of the procedural texture.
enum class Material : std::uint8_t { kGrass, kSoil, kAsphalt, kGravel, kConcrete, kMarking, kPhoto, kFlat };

/// A region painted onto the ground mosaic.
struct GroundPatch {
  Material material = Material::kSoil;
  bool round = false;
  Vec2 center_m;
  Vec2 size_m;  ///< rectangle sides (x, y before yaw) or diameter in x
  double yaw_rad = 0.0;
  cv::Scalar color_bgr;  ///< kFlat only
};

struct Road {
  std::vector<Vec2> points_m;
  double width_m = 6.0;
  bool markings = true;
};

struct Orthophoto {
  std::string path;  ///< resolved absolute path; empty = none
  double m_per_px = 0.0;
  Vec2 origin_m;  ///< ground position of pixel (0,0)'s centre
};

/// A vertical prism: footprint polygon (ground frame, counter-clockwise seen from above is not
/// required: the renderer orients it) and height.
struct PrismShape {
  std::string kind;
  bool round = false;
  Vec2 size_m;  ///< rectangle sides along the object's own x, y; round: diameter in x (and y)
  double height_m = 1.0;
  cv::Scalar top_bgr;
  cv::Scalar wall_bgr;
};

struct Obstacle {
  PrismShape shape;
  Vec2 center_m;
  double yaw_rad = 0.0;
  bool draw_image = true;  ///< false: already visible in the orthophoto; depth, range finder and truth only
};

/// One sample of a replayed trajectory.
struct TrajectorySample {
  double t_s = 0.0;
  Vec2 position_m;
  Vec2 velocity_mps;
};

enum class PathMode { kOnce, kLoop, kPingPong };

struct MovingObject {
  int id = 0;
  PrismShape shape;
  // Waypoint path (when samples is empty).
  std::vector<Vec2> path_m;
  double speed_mps = 0.0;
  double start_s = 0.0;
  PathMode mode = PathMode::kOnce;
  // Replayed trajectory (sorted by time); outside its time span the object is absent.
  std::vector<TrajectorySample> samples;
};

/// Object pose at a time.
struct ObjectPose {
  bool present = false;  ///< false before a replayed trajectory starts or after it ends
  Vec2 position_m;
  Vec2 velocity_mps;
  double heading_rad = 0.0;
};
ObjectPose objectPoseAt(const MovingObject& object, double t_s);

struct ScriptStep {
  double until_s = 1e300;
  SetpointMode mode = SetpointMode::kNone;  ///< kNone = hover
  Vec3 value;  ///< position_m or velocity_mps
};

struct Scenario {
  std::string name = "default";
  std::uint32_t seed = 0;
  // camera
  int width_px = 1280;
  int height_px = 720;
  double fx_px = 1000.0;
  double fps = 30.0;
  /// Lens (docs/cameras.md): "pinhole" (ideal, the default), "radtan" or "fisheye", with its
  /// coefficients (radtan k1 k2 p1 p2 [k3], fisheye k1..k4); or a calibration file (OpenCV or ROS
  /// YAML) that gives fx, fy, cx, cy and the lens. hfov_deg > 0 sets fx from the horizontal field
  /// of view through the lens model instead of fx_px.
  std::string camera_model = "pinhole";
  std::vector<double> camera_distortion;
  std::string camera_calibration_file;
  double camera_hfov_deg = -1.0;
  /// A lens is rendered through a wider pinhole then remapped; rays farther off the optical axis
  /// than this are not simulated (black, not free, no depth).
  double max_render_angle_deg = 80.0;
  /// Pixel budget of that wider pinhole (megapixels); above it its focal length is reduced.
  double max_render_mpx = 40.0;
  // run
  double max_duration_s = 300.0;
  double stop_after_landed_s = 1.0;
  // ground
  Material ground_material = Material::kGrass;
  double extent_m[4] = {-25.0, -25.0, 25.0, 25.0};
  double ground_m_per_px = 0.025;
  double contrast = 1.0;
  Orthophoto orthophoto;
  std::vector<GroundPatch> patches;
  std::vector<Road> roads;
  // sun
  double sun_azimuth_rad = 135.0 * 3.14159265358979323846 / 180.0;
  double sun_elevation_rad = 50.0 * 3.14159265358979323846 / 180.0;
  double shadow_strength = 0.45;
  double roof_texture_per_m2 = 0.0;  ///< render.roof_texture_per_m2: marks per m^2 on building roofs (0: flat colour)
  // scene
  std::vector<Obstacle> obstacles;
  std::vector<MovingObject> objects;
  // drone
  Vec3 start_m{0.0, 0.0, 20.0};
  double start_yaw_rad = 0.0;
  double max_horizontal_speed_mps = 5.0;
  double max_vertical_speed_mps = 2.0;
  double max_accel_mps2 = 3.0;
  double position_gain = 1.0;
  double drone_radius_m = 0.5;
  std::string control = "auto";
  std::vector<ScriptStep> script;
  // sensors
  bool depth_enabled = true;
  double depth_noise_k = 0.001;
  double depth_invalid_fraction = 0.0;
  double depth_max_range_m = 40.0;
  double rangefinder_noise_m = 0.02;
  double rangefinder_dropout_probability = 0.0;
  double rangefinder_max_range_m = 60.0;
  double rangefinder_min_range_m = 0.0;
  double image_noise_sigma = 2.0;
  bool motion_blur = false;
  double exposure_s = 0.01;
};

/// Every number in a scenario (coordinates in metres, sizes, times, speeds) must lie within this
/// magnitude (100 km, about 28 h); the seed within 0..2^32-1.
inline constexpr double kMaxScenarioMagnitude = 1e5;

/// Apply "a.b.0.c=value;x=y" overrides to a YAML document (maps are created as needed; integer
/// keys index sequences). Returns an error naming the bad override, also when the path walks into
/// a plain value, or into a list with a key that is no entry number (yaml-cpp would throw, or
/// silently turn the value or list into a map).
Status applyOverrides(YAML::Node& root, const std::string& overrides);

/// Which steps walkKeyPath may take.
enum class KeySteps {
  kMapsOnly,            ///< the plugin's parameters: every step a map (a list is refused like a value)
  kMapsAndListEntries,  ///< `set`: a step into a list is an entry number within it
};

/// The node at `path` under `root` (a map), for overrides to write into: each step into a map
/// created as an empty map when absent or null. A step holding a value (or a list, with kMapsOnly)
/// is refused, naming the path, instead of being replaced (which would hide a malformed scenario
/// section); a list step that is no entry number, or out of range, likewise. The one walker of
/// `set` (applyOverrides) and the plugin's parameters.
Status walkKeyPath(YAML::Node& root, const std::vector<std::string>& path, KeySteps steps, YAML::Node& out);

/// The first `count` parts of a key path, dotted again ("sensors.depth").
std::string joinPath(const std::vector<std::string>& parts, std::size_t count = std::string::npos);

/// Parse a scenario document. `base_dir` resolves relative paths; `data_dir` replaces ${data_dir}.
/// Errors name the key (e.g. "obstacles[2].size_m: expected 2 numbers").
Status parseScenario(const YAML::Node& root, const std::string& base_dir, const std::string& data_dir,
                     Scenario& out);

/// A random dynamic scene as a YAML document (so that overrides apply to it as to a file).
/// `random_options` (a scenario's `random:` map) may set extent_m (half-width, up to
/// kMaxRandomHalfExtentM) and [min, max] counts (up to kMaxRandomCount); an error names the option.
Status randomScenarioDocument(std::uint32_t seed, const YAML::Node& random_options, YAML::Node& out);

/// A scenario file's text as the document parseScenario reads: parsed, checked for duplicate keys and
/// depth, a map (or empty), and a `random: {generate: true, ...}` file replaced by the scene it
/// generates (seeded by the file's `seed`). Errors name `name` and the line. The plugin and the
/// scenario fuzz target both load through this.
Status scenarioDocumentFromText(const std::string& text, const std::string& name, YAML::Node& doc);
inline constexpr int kMaxRandomCount = 1000;
inline constexpr double kMaxRandomHalfExtentM = 10000.0;

/// Default shape of an object or obstacle kind ("person", "cyclist", "car", "building", ...).
PrismShape defaultShape(const std::string& kind);

}  // namespace safeland::sim
