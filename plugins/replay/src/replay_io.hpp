#pragma once
/// What the replay source reads from files, as functions of bytes: the telemetry CSV, and the image
/// and depth decoding. Kept apart from the stage so that the fuzz targets (plugins/replay/fuzz/)
/// call exactly what the source calls. Every error names the file (and the row or column).
#include <cstdint>
#include <istream>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <safeland/status.hpp>

namespace safeland::replay {

/// Limits on what the replay source reads (a bad file is refused, not decoded or read to the end; the
/// file sizes are safeland's own, safeland/input_files.hpp).
inline constexpr std::size_t kMaxTelemetryColumns = 256;
/// Telemetry values beyond this magnitude are refused (10 000 km, 10^7 px, 10^7 s: no real value is
/// near it, and larger ones overflow the camera model's and the occupancy's arithmetic).
inline constexpr double kMaxTelemetryMagnitude = 1e7;

/// One telemetry row: what the CSV says about one frame (NaN = not given).
struct TelemetryRow {
  double time_s = NAN, altitude_m = NAN, fx_px = NAN, x_m = NAN, y_m = NAN, yaw_rad = NAN;
};

/// The CSV column names (the source's *_column parameters).
struct TelemetryColumns {
  std::string file = "file", time = "time_s", altitude = "altitude_m", fx = "fx_px", x = "x_m", y = "y_m",
              yaw = "yaw_rad";
};

/// Rows matched by file name (when the file column exists) or by order.
struct Telemetry {
  std::vector<TelemetryRow> by_order;
  std::map<std::string, TelemetryRow> by_file;
  bool empty() const { return by_order.empty() && by_file.empty(); }
};

/// Parse a telemetry CSV (header row, one row per frame). `path` names the file in errors;
/// `altitude_fixed` = the source has a fixed altitude, so the altitude column is optional.
Status parseTelemetryCsv(std::istream& in, const std::string& path, const TelemetryColumns& columns,
                         bool altitude_fixed, Telemetry& out);

/// Decode an encoded colour image (`name` for errors): refused before decoding when truncated, or when
/// its header gives more than `max_pixels` pixels; any decoder error names the file.
Status decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& name, double max_pixels, cv::Mat& image_bgr);

/// Decode a depth frame into metres (CV_32FC1, NaN = no reading): 16-bit images are scaled by
/// `depth_scale_m` (0 = no reading), float images are metres. Must be `size`. Same limits as decodeImage.
Status decodeDepth(const std::vector<std::uint8_t>& bytes, const std::string& name, cv::Size size, double depth_scale_m,
                   double max_pixels, cv::Mat& depth_m);

}  // namespace safeland::replay
