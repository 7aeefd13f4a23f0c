// Builds real Marvelmind streaming frames (what a hedgehog sends over USB) for the simulator:
// position in mm (code 0x0011), raw IMU (0x0003) and fused IMU (0x0005), each framed as
// ff 47 | code LE | N | payload | CRC-16/MODBUS LE (marvelmind.md §1.2, §2.3, §2.5, §2.6), plus
// the quantisers from SI units to the wire's integers. Pure, no allocation: real-time safe.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace adpilot::sim::marvelmind {

inline constexpr std::size_t kPositionMmFrameSize = 5 + 22 + 2;  // 29
inline constexpr std::size_t kImuRawFrameSize = 5 + 32 + 2;      // 39
inline constexpr std::size_t kImuFusedFrameSize = 5 + 42 + 2;    // 49

// 0x0011 payload fields (§2.3), wire units.
struct PositionMm {
  std::uint32_t timestamp_ms = 0;  // ms since the device's latest wake-up
  std::int32_t x_mm = 0, y_mm = 0, z_mm = 0;
  std::uint8_t flags = 0x02;  // bit 1: timestamp in ms (FW >= 5.20); bit 0 = coordinates n/a
  std::uint8_t address = 0;
  std::uint16_t orientation = 0x2000;  // bit 13: pair orientation not applicable
  std::uint16_t latency_ms = 0;        // time from ultrasound emission to sending
};

// 0x0003 payload fields (§2.5), wire units.
struct ImuRaw {
  std::array<std::int16_t, 3> accel_mg{};     // 1 mg/LSB
  std::array<std::int16_t, 3> gyro_lsb{};     // 0.0175 °/s per LSB
  std::array<std::int16_t, 3> compass_lsb{};  // X, Y 1100 LSB/G; Z 980 LSB/G
  std::uint8_t address = 0;
  std::uint32_t timestamp_ms = 0;
  std::uint8_t flags = 0x04;  // bit 0 accel n/a, bit 1 gyro n/a, bit 2 compass n/a (no compass)
};

// 0x0005 payload fields (§2.6), wire units.
struct ImuFused {
  std::array<std::int32_t, 3> position_mm{};
  std::array<std::int16_t, 4> quaternion_wxyz{};  // normalised to 10000
  std::array<std::int16_t, 3> velocity_mm_s{};
  std::array<std::int16_t, 3> accel_mm_s2{};
  std::uint8_t address = 0;
  std::uint32_t timestamp_ms = 0;
  std::uint8_t flags = 0;  // bit 0 position, 1 quaternion, 2 velocity, 3 acceleration n/a
};

// Frames one payload: header, payload, CRC. Returns the frame size (payload_size + 7), or 0
// when `capacity` is too small or payload_size > 255.
std::size_t encode_frame(std::uint16_t code, const std::uint8_t* payload, std::size_t payload_size,
                         std::uint8_t* out, std::size_t capacity) noexcept;

// Each returns the frame size, or 0 when `capacity` is too small.
std::size_t encode_position_mm(const PositionMm& p, std::uint8_t* out,
                               std::size_t capacity) noexcept;
std::size_t encode_imu_raw(const ImuRaw& imu, std::uint8_t* out, std::size_t capacity) noexcept;
std::size_t encode_imu_fused(const ImuFused& imu, std::uint8_t* out, std::size_t capacity) noexcept;

// SI → wire quantisers: round to nearest (halves away from zero), saturating at the type's range;
// NaN gives 0.
std::int32_t metres_to_mm(double metres) noexcept;
std::int16_t metres_to_mm16(double metres) noexcept;       // mm/s, mm/s² in int16 fields
std::int16_t radps_to_gyro_lsb(double radps) noexcept;     // 0.0175 °/s per LSB
std::int16_t mps2_to_mg(double mps2) noexcept;             // 1 mg = 9.80665e-3 m/s² per LSB
std::int16_t unit_to_q10000(double value) noexcept;        // quaternion component × 10000
std::uint32_t seconds_to_ms_u32(double seconds) noexcept;  // wraps like the device counter

}  // namespace adpilot::sim::marvelmind
