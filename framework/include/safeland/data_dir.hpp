#pragma once
/// Where the shared real data lives (other people's files, never copied into the project):
/// $SAFELAND_DATA_DIR when set, else the build's default, ../shared/data beside the source tree.
/// Sources substitute it for `${data_dir}` in their paths; tests skip when a file is absent there.
#include <string>

namespace safeland {

std::string sharedDataDir();

}  // namespace safeland
