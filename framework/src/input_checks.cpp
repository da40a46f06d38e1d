// Input sanity checks (input_checks.hpp): cheap enough for every frame (an 8-pixel grid).
#include "safeland/input_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>
#include <opencv2/core.hpp>

namespace safeland {

std::string imageFault(const cv::Mat& image) {
  if (image.empty()) return "empty image";
  if (image.depth() != CV_8U) return {};  // the checks below are for 8-bit images
  // An 8-pixel grid (14,400 samples of a 1280x720 frame, plenty for these statistics); finer on
  // small images, so that there are at least 32 samples across the short side.
  const int kStep = std::clamp(std::min(image.rows, image.cols) / 32, 1, 8);
  const int channels = image.channels();
  // Integer sums of the channel sum (3 x luminance for colour): no division per pixel.
  long long sum = 0, sum_sq = 0, n = 0, white = 0, black = 0;
  const int white_at = 250 * channels, black_at = 5 * channels;
  for (int r = 0; r < image.rows; r += kStep) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(r);
    for (int c = 0; c < image.cols; c += kStep, ++n) {
      const std::uint8_t* px = row + c * channels;
      int v = px[0];
      for (int k = 1; k < channels; ++k) v += px[k];
      sum += v;
      sum_sq += static_cast<long long>(v) * v;
      white += v >= white_at;
      black += v <= black_at;
    }
  }
  const double mean_sum = static_cast<double>(sum) / n;
  const double mean = mean_sum / channels;
  const double stddev = std::sqrt(std::max(0.0, static_cast<double>(sum_sq) / n - mean_sum * mean_sum)) / channels;
  if (white > 0.98 * n) return fmt::format("image saturated white ({:.1f} % of pixels at 250 or more)", 100.0 * white / n);
  if (black > 0.98 * n) return fmt::format("image black ({:.1f} % of pixels at 5 or less)", 100.0 * black / n);
  if (stddev < 2.0)
    return fmt::format("image nearly constant (luminance {:.1f} +- {:.2f} grey levels): lens cap, exposure failure or dead sensor",
                       mean, stddev);
  return {};
}

std::string depthFault(const cv::Mat& depth_m) {
  if (depth_m.empty() || depth_m.type() != CV_32FC1) return {};  // absent, or malformed (stages reject that)
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* row = depth_m.ptr<float>(r);
    for (int c = 0; c < depth_m.cols; ++c)
      if (std::isfinite(row[c]) && row[c] > 0.0f) return {};
  }
  return "depth has no usable pixel (every value NaN, infinite, zero or negative)";
}

std::string inputFault(const Frame& frame) {
  // Close to the ground a downward camera sees a small, defocused patch that may well be uniform, a
  // depth camera is inside its minimum range, and the last metres are flown on the range finder:
  // whole frames are judged from kFrameCheckMinAltitudeM up (and whenever the altitude is unknown).
  const double altitude_m = frame.altitudeM();
  if (altitude_m < kFrameCheckMinAltitudeM) return {};
  if (std::string why = imageFault(frame.image_bgr); !why.empty() && !frame.image_bgr.empty()) return "image: " + why;
  if (std::string why = depthFault(frame.depth_m); !why.empty()) return "depth: " + why;
  return {};
}

std::string encodedImageTruncation(const std::vector<std::uint8_t>& bytes) {
  const auto starts = [&](std::initializer_list<std::uint8_t> magic) {
    return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
  };
  if (starts({0xFF, 0xD8})) {  // JPEG: the last marker is EOI (trailing padding allowed)
    std::size_t end = bytes.size();
    while (end > 2 && (bytes[end - 1] == 0x00 || bytes[end - 1] == 0xFF) && !(bytes[end - 2] == 0xFF && bytes[end - 1] == 0xD9))
      --end;
    if (end >= 4 && bytes[end - 2] == 0xFF && bytes[end - 1] == 0xD9) return {};
    return "JPEG file is truncated (no end-of-image marker)";
  }
  if (starts({0x89, 'P', 'N', 'G'})) {  // PNG: the last chunk is IEND (4-byte length, "IEND", 4-byte CRC)
    static const std::uint8_t kIend[] = {'I', 'E', 'N', 'D'};
    if (bytes.size() >= 12 && std::equal(kIend, kIend + 4, bytes.end() - 8)) return {};
    return "PNG file is truncated (no IEND chunk)";
  }
  return {};  // other formats: no structural check
}

bool encodedImageSize(const std::vector<std::uint8_t>& bytes, std::int64_t& width, std::int64_t& height) {
  const auto be = [&](std::size_t at, int n) {
    std::int64_t v = 0;
    for (int k = 0; k < n; ++k) v = (v << 8) | bytes[at + k];
    return v;
  };
  const auto le32 = [&](std::size_t at) {
    const std::uint32_t u = bytes[at] | (bytes[at + 1] << 8) | (bytes[at + 2] << 16) | (static_cast<std::uint32_t>(bytes[at + 3]) << 24);
    return static_cast<std::int64_t>(static_cast<std::int32_t>(u));
  };
  static const std::uint8_t kPng[] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  if (bytes.size() >= 24 && std::equal(kPng, kPng + 8, bytes.begin()) && bytes[12] == 'I' && bytes[13] == 'H' &&
      bytes[14] == 'D' && bytes[15] == 'R') {  // the PNG signature, then IHDR: width, height (big-endian)
    width = be(16, 4);
    height = be(20, 4);
    return true;
  }
  if (bytes.size() >= 26 && bytes[0] == 'B' && bytes[1] == 'M') {  // BITMAPINFOHEADER: width, height (negative: top-down)
    width = std::abs(le32(18));
    height = std::abs(le32(22));
    return true;
  }
  if (bytes.size() >= 4 && bytes[0] == 0xFF && bytes[1] == 0xD8) {  // JPEG: walk the marker segments to a SOFn
    std::size_t at = 2;
    while (at + 4 <= bytes.size()) {
      if (bytes[at] != 0xFF) return false;
      const std::uint8_t marker = bytes[at + 1];
      if (marker == 0xFF) {  // fill byte
        ++at;
        continue;
      }
      if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length
        at += 2;
        continue;
      }
      if (marker == 0xD9 || marker == 0xDA) return false;  // end of image / start of scan before any frame header
      const std::size_t length = static_cast<std::size_t>(be(at + 2, 2));
      const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
      if (sof) {
        if (length < 7 || at + 9 > bytes.size()) return false;
        height = be(at + 5, 2);  // after the length and the sample precision
        width = be(at + 7, 2);
        return true;
      }
      if (length < 2) return false;
      at += 2 + length;
    }
  }
  return false;
}

namespace {
bool finite2(const Vec2& v) { return std::isfinite(v.x) && std::isfinite(v.y); }
}  // namespace

std::string zonesFault(const ZoneList& zones, int cols, int rows) {
  for (std::size_t i = 0; i < zones.size(); ++i) {
    const LandingZone& z = zones[i];
    const std::string which = fmt::format("zone {} (id {})", i, z.id);
    if (!finite2(z.center_px) || !std::isfinite(z.radius_px) || !finite2(z.center_ground_m) ||
        !std::isfinite(z.diameter_m) || !std::isfinite(z.area_m2))
      return fmt::format("{} is not finite: centre ({}, {}) px, radius {} px, ground ({}, {}) m, diameter {} m, area {} m^2",
                         which, z.center_px.x, z.center_px.y, z.radius_px, z.center_ground_m.x, z.center_ground_m.y,
                         z.diameter_m, z.area_m2);
    if (z.radius_px < 0 || z.diameter_m < 0 || z.area_m2 < 0)
      return fmt::format("{} has a negative size: radius {} px, diameter {} m, area {} m^2", which, z.radius_px,
                         z.diameter_m, z.area_m2);
    if (cols > 0 && rows > 0 &&
        (z.center_px.x < -0.5 || z.center_px.y < -0.5 || z.center_px.x > cols - 0.5 || z.center_px.y > rows - 0.5))
      return fmt::format("{} centre ({:.1f}, {:.1f}) px lies outside the {}x{} image", which, z.center_px.x,
                         z.center_px.y, cols, rows);
  }
  return {};
}

std::string tracksFault(const TrackList& tracks) {
  for (std::size_t i = 0; i < tracks.size(); ++i) {
    const Track& t = tracks[i];
    const std::string which = fmt::format("track {} (id {})", i, t.id);
    const double values[] = {t.center_ground_m.x, t.center_ground_m.y, t.velocity_mps.x, t.velocity_mps.y, t.speed_mps,
                             t.radius_m, t.center_px.x, t.center_px.y};
    for (double v : values)
      if (std::isinf(v)) return which + " has an infinite value";
    const bool position = finite2(t.center_ground_m), velocity = finite2(t.velocity_mps);
    const bool no_position = std::isnan(t.center_ground_m.x) && std::isnan(t.center_ground_m.y);
    const bool no_velocity = std::isnan(t.velocity_mps.x) && std::isnan(t.velocity_mps.y);
    if (!(position && velocity) && !(no_position && no_velocity))
      return fmt::format("{} is half known: ground ({}, {}) m, velocity ({}, {}) m/s (both finite, or both NaN when the "
                         "tracker has no height)", which, t.center_ground_m.x, t.center_ground_m.y, t.velocity_mps.x,
                         t.velocity_mps.y);
    const double speed_mps = velocity ? std::hypot(t.velocity_mps.x, t.velocity_mps.y) : 0.0;
    if (speed_mps > kMaxPlausibleTrackSpeedMps || (std::isfinite(t.speed_mps) && t.speed_mps > kMaxPlausibleTrackSpeedMps))
      return fmt::format("{} moves at {:.4g} m/s, more than any object on the ground ({:g} m/s)", which,
                         std::max(speed_mps, std::isfinite(t.speed_mps) ? t.speed_mps : 0.0), kMaxPlausibleTrackSpeedMps);
    if (t.radius_m < 0) return fmt::format("{} has a negative radius {} m", which, t.radius_m);
  }
  return {};
}

std::string occupancyFault(const OccupancyResult& o) {
  if (!o.valid) return {};
  if (o.rows < 0 || o.cols < 0 || static_cast<long long>(o.rows) * o.cols != static_cast<long long>(o.cells.size()))
    return fmt::format("a {}x{} grid with {} cells", o.rows, o.cols, o.cells.size());
  if (o.freest_cell < -1 || o.freest_cell >= static_cast<int>(o.cells.size()))
    return fmt::format("freest_cell {} is not one of the {} cells", o.freest_cell, o.cells.size());
  if (!finite2(o.steer_direction_ground) || !std::isfinite(o.steer_magnitude) || o.steer_magnitude < 0 || o.steer_magnitude > 1)
    return fmt::format("steering not usable: direction ({}, {}), magnitude {} (finite, 0..1)", o.steer_direction_ground.x,
                       o.steer_direction_ground.y, o.steer_magnitude);
  return {};
}

std::string decisionFault(const Decision& d) {
  const auto finite3 = [](const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
  if (d.setpoint.mode == SetpointMode::kPosition && !finite3(d.setpoint.position_m))
    return fmt::format("position setpoint not finite ({}, {}, {}) m", d.setpoint.position_m.x, d.setpoint.position_m.y,
                       d.setpoint.position_m.z);
  if (d.setpoint.mode == SetpointMode::kVelocity && !finite3(d.setpoint.velocity_mps))
    return fmt::format("velocity setpoint not finite ({}, {}, {}) m/s", d.setpoint.velocity_mps.x, d.setpoint.velocity_mps.y,
                       d.setpoint.velocity_mps.z);
  if (d.setpoint.mode != SetpointMode::kNone && !std::isfinite(d.setpoint.yaw_rad))
    return fmt::format("setpoint yaw not finite ({})", d.setpoint.yaw_rad);
  return {};
}

}  // namespace safeland
