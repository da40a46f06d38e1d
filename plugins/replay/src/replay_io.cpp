// The replay source's file reading (replay_io.hpp): telemetry CSV, image and depth decoding.
#include "replay_io.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <safeland/image_io.hpp>
#include <safeland/input_checks.hpp>

namespace safeland::replay {

namespace {

std::vector<std::string> splitCsvLine(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) {
    cell.erase(0, cell.find_first_not_of(" \t\r"));
    cell.erase(cell.find_last_not_of(" \t\r") + 1);
    cells.push_back(cell);
  }
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

/// Refuse a frame before it is decoded when its header declares more than `max_pixels`; otherwise
/// decode, with an error that names the file.
/// The formats the replay source reads, by their signature (its file extensions: PNG, JPEG, BMP,
/// TIFF, OpenEXR). cv::imdecode picks a decoder by content, whatever the extension, among every
/// format OpenCV was built with (JPEG 2000, Radiance HDR, PFM, Sun raster, ...); some of them it
/// feeds through a temporary file in /tmp. A file that is none of the five is not decoded.
bool knownSignature(const std::vector<std::uint8_t>& b) {
  const auto starts = [&](std::initializer_list<std::uint8_t> magic) {
    return b.size() >= magic.size() && std::equal(magic.begin(), magic.end(), b.begin());
  };
  return starts({0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A}) || starts({0xFF, 0xD8, 0xFF}) || starts({'B', 'M'}) ||
         starts({'I', 'I', 0x2A, 0x00}) || starts({'M', 'M', 0x00, 0x2A}) || starts({0x76, 0x2F, 0x31, 0x01});
}

Status decodeLimited(const std::vector<std::uint8_t>& bytes, const std::string& name, const char* what, double max_pixels,
                     ImageReadMode mode, cv::Mat& out) {
  if (!knownSignature(bytes))
    return Status::invalidInput(fmt::format("{}: {} is not a PNG, JPEG, BMP, TIFF or OpenEXR file (by its first bytes)", name, what));
  std::int64_t width = 0, height = 0;
  if (encodedImageSize(bytes, width, height) && static_cast<double>(width) * static_cast<double>(height) > max_pixels)
    return Status::invalidInput(fmt::format("{}: {} is {}x{} pixels, more than the limit of {:.0f} (max_image_pixels); not decoded",
                                            name, what, width, height, max_pixels));
  // JPEG and PNG through libjpeg / libpng directly (a libjpeg warning is a damaged frame), the
  // rest through OpenCV's codecs (image_io.hpp).
  if (Status s = safeland::decodeImage(bytes, fmt::format("{}: {}", name, what), mode, max_pixels, out); !s.isOk()) return s;
  if (static_cast<double>(out.total()) > max_pixels)  // formats whose header is not read above
    return Status::invalidInput(fmt::format("{}: {} is {}x{} pixels, more than the limit of {:.0f} (max_image_pixels)", name,
                                            what, out.cols, out.rows, max_pixels));
  return Status::ok();
}

}  // namespace

Status parseTelemetryCsv(std::istream& in, const std::string& path, const TelemetryColumns& columns, bool altitude_fixed,
                         Telemetry& out) {
  out = Telemetry{};
  std::string line;
  if (!std::getline(in, line)) return Status::invalidInput(fmt::format("telemetry_csv {}: empty file", path));
  // A UTF-8 byte order mark would make the first column "\xEF\xBB\xBFfile", so matching by file name
  // would silently fall back to row order: refuse it.
  if (line.rfind("\xEF\xBB\xBF", 0) == 0)
    return Status::invalidInput(fmt::format("telemetry_csv {}: starts with a UTF-8 byte order mark; save it without one", path));
  const std::vector<std::string> header = splitCsvLine(line);
  if (header.size() > kMaxTelemetryColumns)
    return Status::invalidInput(fmt::format("telemetry_csv {}: the header has {} columns, more than the limit of {}", path,
                                            header.size(), kMaxTelemetryColumns));
  for (std::size_t i = 0; i < header.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (header[i] == header[j])
        return Status::invalidInput(fmt::format("telemetry_csv {}: column '{}' appears twice in the header (columns {} and {})",
                                                path, header[i], j + 1, i + 1));
  auto column = [&](const std::string& name) -> int {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int file_col = column(columns.file), time_col = column(columns.time), alt_col = column(columns.altitude),
            fx_col = column(columns.fx), x_col = column(columns.x), y_col = column(columns.y), yaw_col = column(columns.yaw);
  if (alt_col < 0 && !altitude_fixed)
    return Status::invalidInput(fmt::format("telemetry_csv {}: no column '{}' (columns: {})", path, columns.altitude,
                                            fmt::join(header, ", ")));
  long long row_number = 1;
  while (std::getline(in, line)) {
    ++row_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> cells = splitCsvLine(line);
    if (cells.size() != header.size())
      return Status::invalidInput(fmt::format("telemetry_csv {}: row {} has {} cells, the header has {}", path, row_number,
                                              cells.size(), header.size()));
    TelemetryRow row;
    // Empty and "nan" cells are "not given"; infinities and magnitudes beyond kMaxTelemetryMagnitude are errors.
    auto number = [&](int col, double& value) -> std::string {
      if (col < 0 || cells[col].empty()) return {};
      try {
        std::size_t used = 0;
        value = std::stod(cells[col], &used);
        if (used != cells[col].size()) return "is not a number";
      } catch (const std::out_of_range&) {
        return "is out of range";
      } catch (const std::exception&) {
        return "is not a number";
      }
      if (std::isinf(value) || std::fabs(value) > kMaxTelemetryMagnitude)
        return fmt::format("is beyond the limit of +-{:g}", kMaxTelemetryMagnitude);
      return {};
    };
    for (auto [col, value] : {std::pair{time_col, &row.time_s}, {alt_col, &row.altitude_m}, {fx_col, &row.fx_px},
                              {x_col, &row.x_m}, {y_col, &row.y_m}, {yaw_col, &row.yaw_rad}})
      if (const std::string problem = number(col, *value); !problem.empty())
        return Status::invalidInput(fmt::format("telemetry_csv {}: row {}, column '{}': '{}' {}", path, row_number, header[col],
                                                cells[col].substr(0, 40), problem));
    if (file_col >= 0) {
      if (!out.by_file.emplace(cells[file_col], row).second)
        return Status::invalidInput(fmt::format("telemetry_csv {}: row {}: file '{}' has a row already", path, row_number,
                                                cells[file_col].substr(0, 200)));
    } else {
      out.by_order.push_back(row);
    }
  }
  if (out.empty()) return Status::invalidInput(fmt::format("telemetry_csv {}: no rows", path));
  return Status::ok();
}

Status decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& name, double max_pixels, cv::Mat& image_bgr) {
  // A truncated JPEG decodes without error, its missing part grey: refuse it by its structure.
  if (const std::string truncated = encodedImageTruncation(bytes); !truncated.empty())
    return Status::invalidInput(fmt::format("{}: {}", name, truncated));
  return decodeLimited(bytes, name, "image", max_pixels, ImageReadMode::kColor, image_bgr);
}

Status decodeDepth(const std::vector<std::uint8_t>& bytes, const std::string& name, cv::Size size, double depth_scale_m,
                   double max_pixels, cv::Mat& depth_m) {
  if (const std::string truncated = encodedImageTruncation(bytes); !truncated.empty())
    return Status::invalidInput(fmt::format("{}: {}", name, truncated));
  cv::Mat raw;
  if (Status s = decodeLimited(bytes, name, "depth image", max_pixels, ImageReadMode::kAnyDepth, raw); !s.isOk()) return s;
  if (raw.size() != size)
    return Status::invalidInput(fmt::format("{}: depth is {}x{} but the image is {}x{}", name, raw.cols, raw.rows, size.width,
                                            size.height));
  if (raw.type() == CV_16UC1) {
    raw.convertTo(depth_m, CV_32F, depth_scale_m);
    depth_m.setTo(std::numeric_limits<float>::quiet_NaN(), raw == 0);  // 0 = no reading
  } else if (raw.type() == CV_32FC1) {
    depth_m = raw;
  } else {
    return Status::invalidInput(fmt::format("{}: depth must be 16-bit (scaled) or 32-bit float, single channel", name));
  }
  return Status::ok();
}

}  // namespace safeland::replay
