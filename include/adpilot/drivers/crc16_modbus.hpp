// CRC-16/MODBUS (poly 0x8005 reflected = 0xA001, init 0xFFFF, no final XOR), the checksum of every
// Marvelmind frame (marvelmind.md §1.3, DOC22 appendix 1).
#pragma once

#include <cstddef>
#include <cstdint>

namespace adpilot::drivers {

// CRC of `size` bytes starting with `seed` (0xFFFF for a fresh CRC; pass a previous result to
// continue). Pure, table-driven, real-time safe. A whole frame including its little-endian CRC
// gives 0 (the residue check).
std::uint16_t crc16_modbus(const std::uint8_t* data, std::size_t size,
                           std::uint16_t seed = 0xFFFF) noexcept;

}  // namespace adpilot::drivers
