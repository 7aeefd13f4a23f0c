// Marvelmind hedgehog streaming-protocol parser: bytes in (any split), samples out in SI units.
// The parser never touches a port: its owner reads a hal::ByteStream and feeds it.
// Protocol facts and section numbers: docs/marvelmind.md (DOC22 = the vendor's "Hardware
// interface and protocols" v2022.08.16).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

namespace adpilot::drivers::marvelmind {

// Frame layout (§1.2): ff | type | code (u16 LE) | N | payload[N] | CRC-16/MODBUS (u16 LE).
inline constexpr std::uint8_t kDestinationStreaming = 0xFF;
inline constexpr std::uint8_t kTypeStreaming = 0x47;
inline constexpr std::uint8_t kTypeDeviceRequest =
    0x4A;  // device asks to send data (§2.9); ignored
inline constexpr std::size_t kHeaderSize = 5;
inline constexpr std::size_t kCrcSize = 2;
inline constexpr std::size_t kMaxFrameSize = kHeaderSize + 255 + kCrcSize;  // 262 bytes

// Data codes of type 0x47 (§2). "Rt" = real-time (Unix ms) timestamp variant, FW >= 7.200 default.
enum class Code : std::uint16_t {
  kPositionCm = 0x0001,
  kBeaconsCm = 0x0002,
  kImuRaw = 0x0003,
  kDistances = 0x0004,
  kImuFused = 0x0005,
  kTelemetry = 0x0006,
  kQuality = 0x0007,
  kPositionMm = 0x0011,
  kBeaconsMm = 0x0012,
  kPositionMmRt = 0x0081,
  kImuRawRt = 0x0083,
  kDistancesRt = 0x0084,
  kImuFusedRt = 0x0085,
};

// Position flag bits (§2.1).
namespace position_flag {
inline constexpr std::uint8_t kCoordinatesUnavailable = 0x01;  // do not use X, Y, Z
inline constexpr std::uint8_t kTimestampInMs = 0x02;           // else 1/64 s ticks (FW < 5.20)
inline constexpr std::uint8_t kUserButton = 0x04;
inline constexpr std::uint8_t kUploadAvailable = 0x08;
inline constexpr std::uint8_t kWantsDownload = 0x10;
inline constexpr std::uint8_t kSecondUserButton = 0x20;
inline constexpr std::uint8_t kOtherHedgehog = 0x40;  // data for another hedgehog than the sender
inline constexpr std::uint8_t kOutOfGeofence = 0x80;  // 0x0011 / 0x0081 only (reserved in 0x0001)
}  // namespace position_flag

// Hedgehog position: codes 0x0001 (cm), 0x0011 (mm), 0x0081 (mm, Unix-ms timestamp).
struct PositionSample {
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;  // host time of the chunk that completed the frame
  std::uint8_t address = 0;           // hedgehog address
  // Device timestamp in µs: for 0x0001/0x0011 time since the device's latest wake-up (converted
  // from 1/64 s ticks when flags bit 1 is clear); for 0x0081 Unix time with an unknown offset
  // to the host clock (§3 pitfall 6).
  std::int64_t device_time_us = 0;
  bool device_time_is_unix = false;  // true for 0x0081
  // Time from ultrasound emission to sending, ms (FW >= 5.88; 0 when not supported): subtract it
  // from receive_utime_us for latency compensation.
  std::uint16_t latency_ms = 0;
  double x_m = 0.0, y_m = 0.0, z_m = 0.0;  // map frame fixed in the Dashboard; z is height
  // False when flags bit 0 says "coordinates unavailable": x/y/z are then NOT a fix and must not
  // be used (the device sends a position frame on every failed measurement too, §3 pitfall 4).
  bool valid = false;
  std::uint8_t flags = 0;  // raw flag byte, bits in position_flag::
  bool user_button = false, second_user_button = false;
  bool other_hedgehog = false;   // flags bit 6
  bool out_of_geofence = false;  // flags bit 7 (always false for 0x0001)
  // Orientation of a hedgehog pair in the XY plane, rad in [0, 2π]; only when available.
  std::optional<double> pair_orientation_rad;
  bool pair_centre = false;  // coordinates are the centre of a hedgehog pair
  // Optional speed extension of 0x0081 (sub-code 1, mm/s on the wire).
  std::optional<std::array<double, 3>> velocity_mps;
};

// Raw IMU: codes 0x0003 / 0x0083 (§2.5).
struct ImuRawSample {
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::uint8_t address = 0;
  std::int64_t device_time_us = 0;
  bool device_time_is_unix = false;
  std::array<double, 3> accel_mps2{};   // 1 mg/LSB
  std::array<double, 3> gyro_radps{};   // 0.0175 deg/s per LSB
  std::array<double, 3> magnetic_uT{};  // X,Y 1100 LSB/gauss, Z 980 LSB/gauss (HW 4.9 only)
  bool accel_valid = false, gyro_valid = false, compass_valid = false;
};

// Processed (fused) IMU: codes 0x0005 / 0x0085 (§2.6). Quaternion convention undocumented:
// validate on the car before using yaw.
struct ImuFusedSample {
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::uint8_t address = 0;
  std::int64_t device_time_us = 0;
  bool device_time_is_unix = false;
  std::array<double, 3> position_m{};
  std::array<double, 4> quaternion_wxyz{};  // normalised to 10000 on the wire
  std::array<double, 3> velocity_mps{};
  std::array<double, 3> accel_mps2{};
  bool position_valid = false, quaternion_valid = false, velocity_valid = false,
       accel_valid = false;
};

// Raw distances hedgehog → beacons: codes 0x0004 / 0x0084 (§2.7).
struct DistancesSample {
  struct Item {
    std::uint8_t beacon_address = 0;  // 0 = item not filled
    double distance_m = 0.0;
    bool valid = false;  // filled and flag bit 0 ("not applicable") clear
  };
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::uint8_t address = 0;  // hedgehog
  std::int64_t device_time_us = 0;
  bool device_time_is_unix = false;
  std::uint16_t latency_ms = 0;
  std::array<Item, 4> items{};
};

// Stationary beacons: codes 0x0002 (cm) / 0x0012 (mm) (§2.4).
struct BeaconsSample {
  static constexpr std::size_t kMaxBeacons = (255 - 1) / 8;  // 31 with the smaller cm entries
  struct Beacon {
    std::uint8_t address = 0;
    double x_m = 0.0, y_m = 0.0, z_m = 0.0;
    bool valid = true;  // 0x0012 flag bit 0 = location not applicable
  };
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::size_t count = 0;
  std::array<Beacon, kMaxBeacons> beacons{};
};

// Telemetry 0x0006 and quality 0x0007 (§2.8).
struct TelemetrySample {
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::uint8_t address = 0;
  double battery_v = 0.0;
  int rssi_dbm = 0;
};
struct QualitySample {
  std::uint16_t code = 0;
  std::int64_t receive_utime_us = 0;
  std::uint8_t address = 0;
  int quality_percent = 0;
  int geofence_zone = 0;  // 0 = no alarm
};

// Receives what the parser decodes. Called synchronously from Parser::feed(); every method has
// an empty default. Implementations in the control loop must not block or allocate.
class Sink {
 public:
  virtual ~Sink() = default;
  virtual void on_position(const PositionSample&) {}
  virtual void on_imu_raw(const ImuRawSample&) {}
  virtual void on_imu_fused(const ImuFusedSample&) {}
  virtual void on_distances(const DistancesSample&) {}
  virtual void on_beacons(const BeaconsSample&) {}
  virtual void on_telemetry(const TelemetrySample&) {}
  virtual void on_quality(const QualitySample&) {}
  // Every frame that passed header, length and CRC checks, before decoding (for recording and
  // for the fuzz target's CRC assertion). `frame` points into the parser's buffer: copy it.
  virtual void on_frame(const std::uint8_t* /*frame*/, std::size_t /*size*/) {}
};

struct ParserConfig {
  // Accept position / IMU / distance samples only from this hedgehog address (none = any).
  std::optional<std::uint8_t> hedgehog_address;
  // Drop position samples flagged "data for another hedgehog" (flags bit 6).
  bool drop_other_hedgehog = false;
  // A partial frame older than this (host time between chunks) is abandoned: resync (§1.5).
  std::int64_t frame_timeout_us = 50'000;
};

// Counters since construction or reset_counters(). All bytes are accounted for:
// bytes_in == bytes_in_frames + bytes_skipped + buffered_bytes().
struct ParserCounters {
  std::uint64_t bytes_in = 0;
  std::uint64_t bytes_in_frames = 0;  // bytes of CRC-valid frames (frames_ok + frames_ignored)
  std::uint64_t bytes_skipped = 0;    // discarded while hunting for a frame start
  std::uint64_t frames_ok = 0;        // CRC-valid frames of type 0x47 (decoded or unknown code)
  std::uint64_t frames_ignored = 0;   // CRC-valid frames of type 0x4A (device requests, §2.9)
  std::uint64_t header_errors = 0;    // 0xFF followed by an unknown packet type
  std::uint64_t length_errors = 0;    // N outside the rule for the code (§2.10)
  std::uint64_t crc_errors = 0;
  std::uint64_t timeouts = 0;           // gaps > frame_timeout_us that abandoned a partial frame
  std::uint64_t unknown_codes = 0;      // CRC-valid frames of a code we do not decode
  std::uint64_t malformed = 0;          // CRC-valid but inconsistent (beacon count vs N)
  std::uint64_t filtered = 0;           // dropped by the address / other-hedgehog filter
  std::uint64_t invalid_positions = 0;  // position samples flagged "coordinates unavailable"
  std::uint64_t positions = 0, imu_raw = 0, imu_fused = 0, distances = 0, beacons = 0,
                telemetry = 0, quality = 0;  // samples delivered, per kind
};

// True when a position sample may be used as a fix: valid coordinates (flags bit 0 clear).
inline bool is_fix(const PositionSample& sample) noexcept {
  return sample.valid;
}

// Length rule for a code of type 0x47 (§2.10): true when N is allowed. Unknown codes accept any N
// (the parser only considers codes <= 0x00FF as streaming data: every documented one is).
bool length_allowed(std::uint16_t code, std::size_t n) noexcept;

// Streaming parser. Fixed 2×262-byte buffer, no allocation after construction, no exceptions,
// no I/O: real-time safe. Resyncs from the byte after a failed candidate's 0xFF, so a stray byte
// or a truncated frame costs at most that frame. Not thread-safe (one owner).
class Parser {
 public:
  explicit Parser(ParserConfig config = {}) noexcept;

  // Consumes `size` bytes received at host time `receive_utime_us` (CLOCK_MONOTONIC µs) and
  // calls `sink` for every sample completed by them. Any split of the stream gives the same
  // samples (unless a gap exceeds frame_timeout_us, which abandons the partial frame).
  void feed(const std::uint8_t* data, std::size_t size, std::int64_t receive_utime_us,
            Sink& sink) noexcept;

  // Drops a partial frame (e.g. after the serial device disconnected); counted as skipped bytes.
  void discard_partial() noexcept;

  // End of input (a capture file ended): abandons incomplete candidates one byte at a time, so
  // complete frames buffered behind a false candidate are still decoded; then drops the rest.
  void finish(Sink& sink) noexcept;

  std::size_t buffered_bytes() const noexcept { return end_ - begin_; }
  const ParserCounters& counters() const noexcept { return counters_; }
  void reset_counters() noexcept { counters_ = {}; }
  const ParserConfig& config() const noexcept { return config_; }

 private:
  // Scans the buffered bytes; with `flush` set, incomplete candidates are abandoned (timeout).
  // Returns true when it abandoned an incomplete candidate.
  bool process(bool flush, Sink& sink) noexcept;
  void drop(std::size_t count) noexcept;
  void decode(const std::uint8_t* frame, std::size_t size, Sink& sink) noexcept;
  // One decoder per frame code, on the payload q of n bytes (its length already checked).
  void decode_position(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                       Sink& sink) noexcept;
  void decode_imu_raw(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                      Sink& sink) noexcept;
  void decode_imu_fused(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                        Sink& sink) noexcept;
  void decode_distances(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                        Sink& sink) noexcept;
  void decode_beacons(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                      Sink& sink) noexcept;
  void decode_telemetry(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                        Sink& sink) noexcept;
  void decode_quality(std::uint16_t code, const std::uint8_t* q, std::size_t n,
                      Sink& sink) noexcept;
  bool address_accepted(std::uint8_t address) const noexcept;

  ParserConfig config_;
  ParserCounters counters_;
  std::array<std::uint8_t, 2 * kMaxFrameSize> buffer_{};
  std::size_t begin_ = 0, end_ = 0;
  std::int64_t last_receive_utime_us_ = 0;
  bool have_last_receive_ = false;
  std::int64_t current_receive_utime_us_ = 0;
};

}  // namespace adpilot::drivers::marvelmind
