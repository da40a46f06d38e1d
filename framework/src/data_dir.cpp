// The shared data folder (data_dir.hpp).
#include "safeland/data_dir.hpp"

#include <cstdlib>

namespace safeland {

std::string sharedDataDir() {
  if (const char* env = std::getenv("SAFELAND_DATA_DIR"); env && *env) return env;
  return SAFELAND_DEFAULT_DATA_DIR;
}

}  // namespace safeland
