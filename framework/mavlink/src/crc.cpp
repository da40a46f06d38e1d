#include "safeland/mavlink/crc.hpp"

namespace safeland::mavlink {

std::uint16_t crcAccumulate(const std::uint8_t* data, std::size_t n, std::uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) crc = crcAccumulate(data[i], crc);
  return crc;
}

std::uint16_t crc16(std::string_view text) {
  std::uint16_t crc = kCrcInit;
  for (char c : text) crc = crcAccumulate(static_cast<std::uint8_t>(c), crc);
  return crc;
}

}  // namespace safeland::mavlink
