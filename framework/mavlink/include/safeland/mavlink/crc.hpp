#pragma once
/// CRC-16/MCRF4XX (the "X.25" checksum of the MAVLink specification): polynomial 0x1021 reflected,
/// initial value 0xFFFF, no final XOR. Check value: "123456789" -> 0x6F91.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace safeland::mavlink {

inline constexpr std::uint16_t kCrcInit = 0xFFFF;

/// One byte into the running checksum `crc`.
constexpr std::uint16_t crcAccumulate(std::uint8_t byte, std::uint16_t crc) {
  std::uint8_t tmp = static_cast<std::uint8_t>(byte ^ static_cast<std::uint8_t>(crc & 0xFF));
  tmp = static_cast<std::uint8_t>(tmp ^ static_cast<std::uint8_t>(tmp << 4));
  return static_cast<std::uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
}

/// `n` bytes into the running checksum `crc` (start with kCrcInit).
std::uint16_t crcAccumulate(const std::uint8_t* data, std::size_t n, std::uint16_t crc);

/// The checksum of `text`'s bytes, from kCrcInit.
std::uint16_t crc16(std::string_view text);

}  // namespace safeland::mavlink
