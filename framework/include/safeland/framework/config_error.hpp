#pragma once
#include <string>
#include <vector>

namespace safeland {

/// Where a configuration value came from: a YAML file position (1-based line and column) or a
/// command-line override (file "--set", line = index of the override, column 0).
struct SourceLocation {
  std::string file;
  int line = 0;
  int column = 0;
};

struct ConfigError {
  SourceLocation where;
  std::string message;
  /// "file:line:col: message" (or "file: message" when no position is known).
  std::string format() const;
};

/// Closest candidate by edit distance, or empty when none is close enough to suggest.
std::string didYouMean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace safeland
