#pragma once
/// Checks for the files a sink writes: names stay inside the run's output directory, and a planted
/// symbolic link is never written through (docs/reliability.md, "Outputs").
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "safeland/params.hpp"

namespace safeland {

/// The lock file Pipeline::openSinks holds in the output folder for the run's life (one run per
/// folder). flock(2) locks die with their process, so a crashed run leaves the file but no stale
/// lock. No sink may write a file of this name.
inline constexpr const char* kOutputLockFile = ".safeland-run.lock";

/// The ParamSpec::unit that marks a parameter as the name of a file (or folder) a stage writes in
/// the output directory. Validation refuses two such parameters, of one stage or of two, that name
/// the same file, or a file and something inside it (two sinks would overwrite each other).
inline constexpr const char* kOutputFileUnit = "output file";
inline constexpr const char* kOutputFolderUnit = "output folder";

/// A text parameter naming a file a sink writes, relative to the output directory.
inline ParamSpec outputFileParam(std::string name, std::string default_value, std::string doc) {
  ParamSpec spec = ParamSpec::text(std::move(name), std::move(default_value), std::move(doc));
  spec.unit = kOutputFileUnit;
  return spec;
}
/// A text parameter naming a folder a sink writes files into, relative to the output directory.
inline ParamSpec outputFolderParam(std::string name, std::string default_value, std::string doc) {
  ParamSpec spec = ParamSpec::text(std::move(name), std::move(default_value), std::move(doc));
  spec.unit = kOutputFolderUnit;
  return spec;
}

/// Why `name` (the value of parameter `param`) cannot name a file inside the output directory:
/// empty, an absolute path, or a path with a ".." component. Empty when it can.
inline std::string outputNameProblem(const std::string& param, const std::string& name) {
  if (name.empty()) return param + " is empty";
  const std::filesystem::path path(name);
  if (path.is_absolute()) return param + " '" + name + "' is an absolute path; give a name relative to the output directory";
  if (path.lexically_normal() == kOutputLockFile) return param + " '" + name + "' is the output folder's run lock";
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

/// Writes `text` to `path` whole or not at all: into `<path>.partial`, then renamed over `path`, so
/// a reader never sees half a file. Refuses a symbolic link at `path`. Returns why it failed (with
/// the system's reason), empty on success; nothing is left behind on failure.
inline std::string writeFileWhole(const std::filesystem::path& path, const std::string& text) {
  if (std::string problem = symlinkProblem(path); !problem.empty()) return problem;
  std::filesystem::path temporary = path;
  temporary += ".partial";
  std::error_code ec;
  {
    std::ofstream out(temporary, std::ios::out | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) {
      const std::string reason = std::strerror(errno);
      std::filesystem::remove(temporary, ec);
      return "cannot write " + path.string() + ": " + reason;
    }
  }
  std::filesystem::rename(temporary, path, ec);
  if (ec) {
    const std::string reason = ec.message();
    std::filesystem::remove(temporary, ec);
    return "cannot write " + path.string() + ": " + reason;
  }
  return "";
}

}  // namespace safeland
