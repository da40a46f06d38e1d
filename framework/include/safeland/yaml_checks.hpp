#pragma once
/// Checks yaml-cpp 0.7 does not make: a key given twice in one mapping (yaml-cpp keeps both and a
/// lookup returns the first, so `{clearance_s: 20, clearance_s: 0}` would silently mean 20),
/// nesting deep enough to exhaust a recursive walk, and aliases that multiply the tree.
/// Header-only: include it where yaml-cpp is linked (the pipeline loader, scenario files of a plugin).
#include <functional>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace safeland {

inline constexpr int kMaxYamlDepth = 64;
/// Nodes in the tree as a reader walks it, an alias counting again each time it is used: aliases
/// of aliases make a 500-byte file into 10^8 nodes (a "billion laughs"), and every walk over it,
/// this one first, would run for minutes. Far above any file the project ships (a few hundred nodes).
inline constexpr long kMaxYamlNodes = 100000;

namespace detail {
/// site: where the node is used (its key in a mapping, its sequence for an item): an alias's node
/// carries its anchor's place, not the alias's.
inline int checkYamlStructureWalk(const YAML::Node& node, const YAML::Node& site,
                                  const std::function<void(const YAML::Node&, const std::string&)>& report, int depth,
                                  long& nodes_left, std::vector<YAML::Node>& path) {
  // An alias inside its own anchor makes the tree a cycle: a reader would never reach its end.
  for (const YAML::Node& enclosing : path)
    if (enclosing.is(node)) {
      report(site, "YAML alias inside its own anchor (line " + std::to_string(node.Mark().line + 1) +
                       "): the node contains itself, a cycle");
      return 1;
    }
  if (--nodes_left < 0) {
    if (nodes_left == -1)  // once, at the node that went over
      report(node, "YAML expands to more than " + std::to_string(kMaxYamlNodes) +
                       " nodes (each use of an alias repeats its anchor's nodes); refused before it is read");
    return 1;
  }
  if (depth > kMaxYamlDepth) {
    report(node, "YAML nested deeper than " + std::to_string(kMaxYamlDepth) + " levels");
    return 1;
  }
  int reports = 0;
  path.push_back(node);
  struct PopOnReturn {
    std::vector<YAML::Node>& path;
    ~PopOnReturn() { path.pop_back(); }
  } pop{path};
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
      reports += checkYamlStructureWalk(it->second, key, report, depth + 1, nodes_left, path);
      if (nodes_left < 0) return reports;
      if (reports > 0 && depth > kMaxYamlDepth - 1) return reports;
    }
  } else if (node.IsSequence()) {
    for (const YAML::Node& item : node) {
      reports += checkYamlStructureWalk(item, node, report, depth + 1, nodes_left, path);
      if (nodes_left < 0) return reports;
      if (reports > 0 && depth >= kMaxYamlDepth) return reports;
    }
  }
  return reports;
}
}  // namespace detail

/// Calls `report(node, message)` for every duplicate key (at the second occurrence, naming the line
/// of the first), for an alias used inside its own anchor (a cycle), once for a tree nested deeper
/// than kMaxYamlDepth, and once (ending the walk) for a tree of more than kMaxYamlNodes nodes.
/// Each problem is reported once, at its place in the file: the walk meets an anchor's nodes again
/// at every use of an alias (a fuzzed 550-byte file with a cycle gave 34,251 lines, the same errors
/// thousands of times each). Returns the number of reports.
inline int checkYamlStructure(const YAML::Node& node, const std::function<void(const YAML::Node&, const std::string&)>& report,
                              int depth = 0) {
  long nodes_left = kMaxYamlNodes;
  std::set<std::tuple<int, int, std::string>> reported;  // line, column, message
  int reports = 0;
  const auto report_once = [&](const YAML::Node& at, const std::string& message) {
    if (!reported.emplace(at.Mark().line, at.Mark().column, message).second) return;
    ++reports;
    report(at, message);
  };
  std::vector<YAML::Node> path;
  path.reserve(kMaxYamlDepth + 2);
  detail::checkYamlStructureWalk(node, node, report_once, depth, nodes_left, path);
  return reports;
}

}  // namespace safeland
