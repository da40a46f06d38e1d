#pragma once
/// Reading a file the project does not trust the size or kind of: it must be a regular file (not a
/// device such as /dev/zero or /dev/urandom, a FIFO, a folder) of at most a given size, checked
/// before anything is read. Used for pipeline files, scenario files, telemetry CSVs, image files,
/// trajectory and EXIF CSVs, class tables and calibration files.
#include <cstdint>
#include <string>
#include <vector>

#include "safeland/status.hpp"

namespace safeland {

/// The limits safeland applies to the files it reads (each reader names its own in its errors).
inline constexpr std::uint64_t kMaxPipelineFileBytes = 4ull << 20;  ///< a pipeline YAML file: 4 MiB
inline constexpr std::uint64_t kMaxScenarioFileBytes = 16ull << 20;  ///< a simulator scenario: 16 MiB
inline constexpr std::uint64_t kMaxTableFileBytes = 64ull << 20;  ///< a CSV table (trajectories, EXIF rows): 64 MiB
inline constexpr std::uint64_t kMaxSmallFileBytes = 64ull << 10;  ///< a class table or a file holding one number: 64 KiB
inline constexpr std::uint64_t kMaxTelemetryFileBytes = 256ull << 20;  ///< a replay telemetry CSV: 256 MiB
inline constexpr std::uint64_t kMaxImageFileBytes = 512ull << 20;  ///< one encoded image or depth file: 512 MiB
inline constexpr std::uint64_t kMaxCalibrationFileBytes = 1ull << 20;  ///< a camera calibration file: 1 MiB

/// Empty when `path` is a regular file of at most `max_bytes`; else why not, naming `what` and the
/// path ("telemetry_csv /x: not a regular file ...", "... 3000000000 bytes, more than the limit of ...");
/// with `what` empty, the reason alone.
std::string regularFileProblem(const std::string& path, std::uint64_t max_bytes, const std::string& what);

/// regularFileProblem, then the whole file into `bytes` (or `text`); invalidInput with that message.
Status readRegularFile(const std::string& path, std::uint64_t max_bytes, const std::string& what,
                       std::vector<std::uint8_t>& bytes);
Status readRegularFile(const std::string& path, std::uint64_t max_bytes, const std::string& what, std::string& text);

}  // namespace safeland
