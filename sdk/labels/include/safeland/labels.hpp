#pragma once
/// Per-pixel class labels of real images and their class tables (configs/classes/*.yaml): the
/// labelled source turns them into ground truth, `safeland detect --labels` into what lies under
/// each zone. Header-only; the named SDK library safeland::labels.
///
/// A class table is YAML: `encoding: id` (single-channel label values, the default) or `rgb` (label
/// colours), and `classes`, each `{name, role, value}` or `{name, role, rgb: [r, g, b]}`. Roles:
/// landable and road (free ground), obstacle, moving, water (not free), ignore (neither:
/// boundaries, no data). Label values the table does not list count as ignore.
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/status.hpp>
#include <safeland/input_files.hpp>
#include <safeland/yaml_checks.hpp>

namespace safeland {

enum class LabelRole { kLandable, kRoad, kObstacle, kMoving, kWater, kIgnore };

struct LabelClass {
  std::string name;
  LabelRole role = LabelRole::kIgnore;
  int id = -1;      ///< single-channel label value (encoding: id)
  cv::Vec3b bgr{};  ///< label colour (encoding: rgb), stored as OpenCV's BGR
};

struct ClassTable {
  bool rgb = false;  ///< labels are colours (3 channels), else single-channel values
  std::vector<LabelClass> classes;
};

/// Reads the class table at `path`. Errors name the file and line ("class table PATH:LINE:COL: ...").
inline Status loadClassTable(const std::string& path, ClassTable& table) {
  std::string text;
  if (Status read = readRegularFile(path, kMaxSmallFileBytes, "class table", text); !read.isOk()) return read;
  YAML::Node doc;
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Status::invalidInput(fmt::format("class table {}:{}:{}: {}", path, e.mark.line + 1, e.mark.column + 1, e.msg));
  }
  std::string structure;
  checkYamlStructure(doc, [&](const YAML::Node& node, const std::string& message) {
    if (structure.empty()) structure = fmt::format("{}:{}:{}: {}", path, node.Mark().line + 1, node.Mark().column + 1, message);
  });
  if (!structure.empty()) return Status::invalidInput("class table " + structure);
  // yaml-cpp's operator[] throws on a value and turns a list into a map: check the kind first.
  if (!doc.IsMap())
    return Status::invalidInput(fmt::format("class table {}: expected a map with 'classes' (and 'encoding'), got {}", path,
                                            doc.IsSequence() ? "a list" : doc.IsScalar() ? "a value" : "nothing"));
  const std::string encoding = doc["encoding"] ? doc["encoding"].as<std::string>("") : "id";
  if (encoding != "id" && encoding != "rgb") return Status::invalidInput(fmt::format("class table {}: encoding must be id or rgb", path));
  table = ClassTable{};
  table.rgb = encoding == "rgb";
  const YAML::Node classes = doc["classes"];
  if (!classes || !classes.IsSequence() || classes.size() == 0)
    return Status::invalidInput(fmt::format("class table {}: 'classes' must be a non-empty list", path));
  static const std::vector<std::pair<std::string, LabelRole>> kRoles = {
      {"landable", LabelRole::kLandable}, {"road", LabelRole::kRoad},   {"obstacle", LabelRole::kObstacle},
      {"moving", LabelRole::kMoving},     {"water", LabelRole::kWater}, {"ignore", LabelRole::kIgnore}};
  for (const YAML::Node& c : classes) {
    const auto where = fmt::format("{}:{}", path, c.Mark().line + 1);
    LabelClass entry;
    try {
      entry.name = c["name"].as<std::string>();
      const std::string role = c["role"].as<std::string>();
      const auto it = std::find_if(kRoles.begin(), kRoles.end(), [&](const auto& r) { return r.first == role; });
      if (it == kRoles.end())
        return Status::invalidInput(fmt::format("class table {}: role '{}' is none of landable, road, obstacle, moving, water, ignore", where, role));
      entry.role = it->second;
      if (table.rgb) {
        const auto rgb = c["rgb"].as<std::vector<int>>();
        if (rgb.size() != 3) return Status::invalidInput(fmt::format("class table {}: rgb needs three values", where));
        entry.bgr = cv::Vec3b(cv::saturate_cast<uchar>(rgb[2]), cv::saturate_cast<uchar>(rgb[1]), cv::saturate_cast<uchar>(rgb[0]));
      } else {
        entry.id = c["value"].as<int>();
        if (entry.id < 0 || entry.id > 255) return Status::invalidInput(fmt::format("class table {}: value must be 0..255", where));
      }
    } catch (const YAML::Exception&) {
      return Status::invalidInput(fmt::format("class table {}: each class needs name, role and {}", where, table.rgb ? "rgb" : "value"));
    }
    if (table.classes.size() >= 255) return Status::invalidInput(fmt::format("class table {}: more than 255 classes", where));
    table.classes.push_back(entry);
  }
  return Status::ok();
}

/// The index into `table.classes` of every pixel of `labels` (CV_8UC1 for id tables, CV_8UC3 BGR for
/// rgb tables), as CV_8UC1; kUnlisted where the table lists no class (a later class wins a tie).
constexpr std::uint8_t kUnlisted = 255;
inline cv::Mat classIndex(const cv::Mat& labels, const ClassTable& table) {
  cv::Mat index(labels.size(), CV_8UC1, cv::Scalar(kUnlisted)), match;
  for (std::size_t i = 0; i < table.classes.size(); ++i) {
    const LabelClass& c = table.classes[i];
    if (table.rgb) cv::inRange(labels, cv::Scalar(c.bgr[0], c.bgr[1], c.bgr[2]), cv::Scalar(c.bgr[0], c.bgr[1], c.bgr[2]), match);
    else cv::compare(labels, c.id, match, cv::CMP_EQ);
    index.setTo(static_cast<int>(i), match);
  }
  return index;
}

}  // namespace safeland
