#pragma once
// Parameter sweeps of mission studies (`safeland eval sweep`): a YAML study file names pipelines,
// seeds, further eval-mission arguments and a grid of `--set` values; every combination of the grid
// is one study (a point), flown by eval-mission into <out>/point-<i>.csv, and the report shows each
// parameter against safety and time to land.
#include <string>
#include <utility>
#include <vector>

#include "mission_rows.hpp"

namespace safeland::eval {

struct SweepStudy {
  std::vector<std::string> pipelines;  ///< absolute paths (relative ones resolved against the study file)
  std::string seeds;                   ///< a seed list ("1-40")
  std::vector<std::string> args;       ///< further eval-mission arguments of every point
  /// The grid: parameter (stage.param) and its values, in the file's order.
  std::vector<std::pair<std::string, std::vector<std::string>>> grid;
};

/// One combination of grid values: (parameter, value) in grid order.
using SweepPoint = std::vector<std::pair<std::string, std::string>>;

/// Read and check a study file; throws std::runtime_error naming the file, line and key.
SweepStudy readSweepStudy(const std::string& path);

/// Every combination of the grid, the last parameter varying fastest (so the file's order reads
/// like nested loops). At most 10,000 points.
std::vector<SweepPoint> expandGrid(const SweepStudy& study);

/// eval-mission's arguments for one point (without the program name): pipelines, seeds, the study's
/// arguments, one --set per grid value, and the point's --csv / --markdown in `out_dir`.
std::vector<std::string> pointArguments(const SweepStudy& study, const SweepPoint& point, std::size_t index,
                                        const std::string& out_dir);
std::string pointCsv(const std::string& out_dir, std::size_t index);

/// The report of a finished sweep from its points' CSVs: writes <out>/sweep.csv, sweep.md and
/// sweep.html (a table, and per parameter safety and mean time to land against its value, one line
/// per pipeline). Points whose CSV is missing are listed as missing. Returns the Markdown table.
std::string writeSweepReport(const SweepStudy& study, const std::vector<SweepPoint>& points, const std::string& out_dir);

}  // namespace safeland::eval
