#pragma once
/// Checks yaml-cpp 0.7 does not make: a key given twice in one mapping (yaml-cpp keeps both and a
/// lookup returns the first, so `{clearance_s: 20, clearance_s: 0}` would silently mean 20), and
/// nesting deep enough to exhaust a recursive walk. Header-only: include it where yaml-cpp is linked
/// (the pipeline loader, scenario files of a plugin).
#include <functional>
#include <map>
#include <string>

#include <yaml-cpp/yaml.h>

namespace safeland {

inline constexpr int kMaxYamlDepth = 64;

/// Calls `report(node, message)` for every duplicate key (at the second occurrence, naming the line
/// of the first) and once for a tree nested deeper than kMaxYamlDepth. Returns the number of reports.
inline int checkYamlStructure(const YAML::Node& node, const std::function<void(const YAML::Node&, const std::string&)>& report,
                              int depth = 0) {
  if (depth > kMaxYamlDepth) {
    report(node, "YAML nested deeper than " + std::to_string(kMaxYamlDepth) + " levels");
    return 1;
  }
  int reports = 0;
  if (node.IsMap()) {
    std::map<std::string, int> first_line;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const YAML::Node key = it->first;
      if (key.IsScalar()) {
        const auto [seen, inserted] = first_line.emplace(key.Scalar(), key.Mark().line + 1);
        if (!inserted) {
          report(key, "duplicate key '" + key.Scalar() + "' (first given on line " + std::to_string(seen->second) +
                          "; YAML keys must be unique in a mapping)");
          ++reports;
        }
      }
      reports += checkYamlStructure(it->second, report, depth + 1);
      if (reports > 0 && depth > kMaxYamlDepth - 1) return reports;
    }
  } else if (node.IsSequence()) {
    for (const YAML::Node& item : node) {
      reports += checkYamlStructure(item, report, depth + 1);
      if (reports > 0 && depth >= kMaxYamlDepth) return reports;
    }
  }
  return reports;
}

}  // namespace safeland
