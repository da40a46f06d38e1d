#pragma once
/// Checks for the files a sink writes: names stay inside the run's output directory, and a planted
/// symbolic link is never written through (docs/reliability.md, "Outputs").
#include <filesystem>
#include <string>
#include <system_error>

namespace safeland {

/// Why `name` (the value of parameter `param`) cannot name a file inside the output directory:
/// empty, an absolute path, or a path with a ".." component. Empty when it can.
inline std::string outputNameProblem(const std::string& param, const std::string& name) {
  if (name.empty()) return param + " is empty";
  const std::filesystem::path path(name);
  if (path.is_absolute()) return param + " '" + name + "' is an absolute path; give a name relative to the output directory";
  for (const auto& part : path)
    if (part == "..") return param + " '" + name + "' leaves the output directory ('..')";
  return "";
}

/// Non-empty when `path` is a symbolic link, which a sink must not follow (it would overwrite
/// whatever the link points at).
inline std::string symlinkProblem(const std::filesystem::path& path) {
  std::error_code ec;
  return std::filesystem::is_symlink(std::filesystem::symlink_status(path, ec))
             ? "refusing to write through the symbolic link " + path.string()
             : "";
}

}  // namespace safeland
