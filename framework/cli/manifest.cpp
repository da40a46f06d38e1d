// safeland-manifest LIBRARY [--output FILE]: opens one plugin library, checks its stamp, and writes
// the manifest the loader reads instead of opening libraries (LIBRARY.manifest.json beside it by
// default): its stamp and each type's whole descriptor (ports, parameter schema). safeland_add_plugin
// runs it after each link, so the manifest is made from the library's own descriptors and every fact
// stays declared once. Also `safeland manifest LIBRARY`.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "safeland/framework/plugin_loader.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  std::string library, output;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if ((arg == "--output" || arg == "-o") && i + 1 < argc) {
      output = argv[++i];
    } else if (arg == "--help" || arg == "-h") {
      std::cout << "usage: safeland-manifest LIBRARY [--output FILE]\n"
                   "Writes the manifest of a safeland plugin library (default: LIBRARY.manifest.json).\n";
      return 0;
    } else if (library.empty() && !arg.empty() && arg[0] != '-') {
      library = arg;
    } else {
      std::cerr << "safeland-manifest: unexpected argument '" << arg << "' (usage: safeland-manifest LIBRARY [--output FILE])\n";
      return 2;
    }
  }
  if (library.empty()) {
    std::cerr << "usage: safeland-manifest LIBRARY [--output FILE]\n";
    return 2;
  }
  if (output.empty()) output = safeland::manifestPathFor(library);
  // A stale manifest never survives a failed run: the loader then reports the library as having none.
  std::error_code ec;
  fs::remove(output, ec);
  safeland::PluginManifest manifest;
  const safeland::Status status = safeland::PluginLoader::describeLibrary(fs::absolute(library).string(), manifest);
  if (!status.isOk()) {
    std::cerr << "safeland-manifest: " << status.message() << "\n";
    return 1;
  }
  std::string text;
  try {
    text = safeland::manifestJson(manifest);
  } catch (const std::invalid_argument& e) {
    std::cerr << "safeland-manifest: " << library << ": " << e.what() << "\n";
    return 1;
  }
  // Written whole: a temporary file beside it, then renamed.
  const std::string temporary = output + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) {
      std::cerr << "safeland-manifest: cannot write " << temporary << "\n";
      fs::remove(temporary, ec);
      return 1;
    }
  }
  // Never writable by others, whatever the umask: the loader refuses a world-writable manifest.
  fs::permissions(temporary, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read,
                  ec);
  fs::rename(temporary, output, ec);
  if (ec) {
    std::cerr << "safeland-manifest: cannot rename " << temporary << " to " << output << ": " << ec.message() << "\n";
    fs::remove(temporary, ec);
    return 1;
  }
  return 0;
}
