// CRC-16/MODBUS with a 256-entry table built at compile time from the bitwise definition.
#include "adpilot/drivers/crc16_modbus.hpp"

#include <array>

namespace adpilot::drivers {
namespace {

// The bitwise algorithm of DOC22 appendix 1, applied to one byte value: used only to build the
// table.
constexpr std::uint16_t crc_of_byte(std::uint16_t value) {
  std::uint16_t crc = value;
  for (int bit = 0; bit < 8; ++bit) {
    crc = (crc & 1U) != 0 ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001U)
                          : static_cast<std::uint16_t>(crc >> 1);
  }
  return crc;
}

constexpr std::array<std::uint16_t, 256> make_table() {
  std::array<std::uint16_t, 256> table{};
  for (std::uint16_t i = 0; i < 256; ++i) {
    table[i] = crc_of_byte(i);
  }
  return table;
}

constexpr std::array<std::uint16_t, 256> kTable = make_table();

}  // namespace

std::uint16_t crc16_modbus(const std::uint8_t* data, std::size_t size,
                           std::uint16_t seed) noexcept {
  std::uint16_t crc = seed;
  for (std::size_t i = 0; i < size; ++i) {
    crc = static_cast<std::uint16_t>((crc >> 8) ^ kTable[(crc ^ data[i]) & 0xFFU]);
  }
  return crc;
}

}  // namespace adpilot::drivers
