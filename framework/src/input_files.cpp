// Size- and kind-checked file reading (input_files.hpp).
#include "safeland/input_files.hpp"

#include <filesystem>
#include <fstream>

#include <fmt/format.h>

namespace safeland {

namespace fs = std::filesystem;

std::string regularFileProblem(const std::string& path, std::uint64_t max_bytes, const std::string& what) {
  const std::string prefix = what.empty() ? std::string() : fmt::format("{} {}: ", what, path);
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) return prefix + "no such file";
  if (!fs::is_regular_file(status))
    return prefix + fmt::format("not a regular file ({}); refused before reading",
                       fs::is_directory(status) ? "a folder" : fs::is_character_file(status) ? "a character device"
                                                      : fs::is_fifo(status)               ? "a FIFO"
                                                                                          : "a special file");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return prefix + fmt::format("cannot read its size: {}", ec.message());
  if (size > max_bytes) return prefix + fmt::format("{} bytes, more than the limit of {} bytes; refused before reading", size, max_bytes);
  return {};
}

namespace {

template <typename Buffer>
Status readInto(const std::string& path, std::uint64_t max_bytes, const std::string& what, Buffer& out) {
  if (std::string problem = regularFileProblem(path, max_bytes, what); !problem.empty())
    return Status::invalidInput(std::move(problem));
  std::error_code ec;
  const auto size = static_cast<std::size_t>(fs::file_size(path, ec));
  std::ifstream file(path, std::ios::binary);
  if (!file) return Status::invalidInput(fmt::format("{} {}: cannot open", what, path));
  out.resize(size);
  file.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(size));
  if (static_cast<std::size_t>(file.gcount()) != size || file.peek() != std::char_traits<char>::eof())
    return Status::invalidInput(fmt::format("{} {}: cannot read (the file changed while it was read)", what, path));
  return Status::ok();
}

}  // namespace

Status readRegularFile(const std::string& path, std::uint64_t max_bytes, const std::string& what,
                       std::vector<std::uint8_t>& bytes) {
  return readInto(path, max_bytes, what, bytes);
}

Status readRegularFile(const std::string& path, std::uint64_t max_bytes, const std::string& what, std::string& text) {
  return readInto(path, max_bytes, what, text);
}

}  // namespace safeland
