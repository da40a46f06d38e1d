#pragma once
/// Test support for the independent MAVLink peer (node-mavlink in tests/mavlink_peer, installed by
/// scripts/setup.sh): where it is, and why a test cannot use it here. In-tree tests link
/// safeland::mavlink_node_peer, which defines SAFELAND_MAVLINK_PEER_DIR.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>

namespace safeland::mavlink::testing {

/// The folder of the node-mavlink scripts (tests/mavlink_peer).
inline std::filesystem::path nodePeerDir() { return SAFELAND_MAVLINK_PEER_DIR; }

/// Full path of an executable found in PATH, empty when there is none.
inline std::string findInPath(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::filesystem::path candidate = std::filesystem::path(dir) / program;
    if (std::filesystem::is_regular_file(candidate) && ::access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return {};
}

/// Why node-mavlink cannot be used here (for GTEST_SKIP), empty when it can.
inline std::string nodePeerMissing() {
  if (findInPath("node").empty()) return "node not found in PATH: the node-mavlink peer tests need Node.js";
  if (!std::filesystem::exists(nodePeerDir() / "node_modules" / "node-mavlink" / "package.json"))
    return (nodePeerDir() / "node_modules").string() + " is missing: scripts/setup.sh installs node-mavlink there with npm ci";
  return {};
}

}  // namespace safeland::mavlink::testing
