// libFuzzer target for the Marvelmind parser. Besides "no crash, no UB" (ASan +
// UBSan) it asserts the parser's contract on every input:
//  - every frame the parser accepts has CRC residue 0, a legal size and occurs in the input;
//  - any split of the input gives the same frames and samples as feeding it whole;
//  - every input byte is accounted for (in a frame, skipped, or still buffered);
//  - decoded numbers are finite and invalid positions are never reported as fixes.
// The same function runs under GCC over the committed corpus (marvelmind_fuzz_replay:
// tests/fuzz/fuzz_replay.cpp).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "adpilot/drivers/crc16_modbus.hpp"
#include "adpilot/drivers/marvelmind.hpp"

namespace mm = adpilot::drivers::marvelmind;

namespace {

void require(bool ok) {
  if (!ok) {
    std::abort();
  }
}

bool finite(double v) {
  return std::isfinite(v);
}

// Checks every callback and folds frames and samples into a hash to compare two runs.
struct CheckingSink : mm::Sink {
  const std::uint8_t* input = nullptr;
  std::size_t input_size = 0;
  std::uint64_t hash = 1469598103934665603ULL;  // FNV-1a
  std::uint64_t count = 0;

  void mix(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      hash = (hash ^ b[i]) * 1099511628211ULL;
    }
    ++count;
  }
  void on_frame(const std::uint8_t* f, std::size_t n) override {
    require(n >= mm::kHeaderSize + mm::kCrcSize && n <= mm::kMaxFrameSize);
    require(n == mm::kHeaderSize + f[4] + mm::kCrcSize);
    require(adpilot::drivers::crc16_modbus(f, n) == 0);
    require(f[0] == 0xFF);
    // The frame must be a contiguous run of the input (only meaningful for inputs fed as-is).
    if (input != nullptr) {
      bool found = false;
      for (std::size_t i = 0; !found && i + n <= input_size; ++i) {
        found = std::memcmp(input + i, f, n) == 0;
      }
      require(found);
    }
    mix(f, n);
  }
  void on_position(const mm::PositionSample& s) override {
    require(finite(s.x_m) && finite(s.y_m) && finite(s.z_m));
    require(s.valid == ((s.flags & mm::position_flag::kCoordinatesUnavailable) == 0));
    require(mm::is_fix(s) == s.valid);
    if (s.pair_orientation_rad) {
      require(*s.pair_orientation_rad >= 0.0 && *s.pair_orientation_rad <= 2 * 3.1415927);
    }
    mix(&s.x_m, sizeof s.x_m);
  }
  void on_imu_raw(const mm::ImuRawSample& s) override {
    for (double v : s.accel_mps2)
      require(finite(v));
    mix(&s.accel_mps2[0], sizeof(double));
  }
  void on_imu_fused(const mm::ImuFusedSample& s) override {
    for (double v : s.quaternion_wxyz)
      require(finite(v) && std::fabs(v) <= 3.3);
    mix(&s.position_m[0], sizeof(double));
  }
  void on_distances(const mm::DistancesSample& s) override {
    for (const auto& it : s.items)
      require(finite(it.distance_m) && it.distance_m >= 0.0);
    mix(&s.items[0].distance_m, sizeof(double));
  }
  void on_beacons(const mm::BeaconsSample& s) override {
    require(s.count <= mm::BeaconsSample::kMaxBeacons);
    mix(&s.count, sizeof s.count);
  }
};

void check_accounting(const mm::Parser& p) {
  const auto& c = p.counters();
  require(c.bytes_in == c.bytes_in_frames + c.bytes_skipped + p.buffered_bytes());
  require(p.buffered_bytes() < mm::kMaxFrameSize);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  mm::ParserConfig config;
  if (size > 0 && (data[0] & 0x80) != 0) {
    config.hedgehog_address = data[0] & 0x0F;
  }
  config.drop_other_hedgehog = size > 0 && (data[0] & 0x40) != 0;

  // Whole input at once.
  mm::Parser whole(config);
  CheckingSink a;
  a.input = data;
  a.input_size = size;
  whole.feed(data, size, 0, a);
  check_accounting(whole);

  // The same bytes in chunks whose sizes come from a generator seeded by the input.
  mm::Parser split(config);
  CheckingSink b;
  b.input = data;
  b.input_size = size;
  std::uint32_t state = 2166136261U ^ static_cast<std::uint32_t>(size);
  for (std::size_t i = 0; i < size && i < 8; ++i) {
    state = (state ^ data[i]) * 16777619U;
  }
  for (std::size_t i = 0; i < size;) {
    state = state * 1664525U + 1013904223U;
    std::size_t n = (state >> 24) % 67;  // 0..66 bytes, including empty feeds
    if (n > size - i) {
      n = size - i;
    }
    split.feed(data + i, n, 0, b);
    i += n;
  }
  check_accounting(split);
  require(a.hash == b.hash && a.count == b.count);
  require(std::memcmp(&whole.counters(), &split.counters(), sizeof(mm::ParserCounters)) == 0);

  // With gaps longer than the frame timeout between chunks: only the invariants must hold.
  mm::Parser gappy(config);
  CheckingSink c;
  std::int64_t t_us = 0;
  for (std::size_t i = 0; i < size; i += 16) {
    t_us += 60'000;
    gappy.feed(data + i, size - i < 16 ? size - i : 16, t_us, c);
  }
  check_accounting(gappy);
  gappy.discard_partial();
  require(gappy.buffered_bytes() == 0);
  check_accounting(gappy);

  // End of input: finish() may only add frames (still CRC-checked by the sink) and empties.
  const std::uint64_t before = whole.counters().frames_ok;
  whole.finish(a);
  require(whole.buffered_bytes() == 0 && whole.counters().frames_ok >= before);
  check_accounting(whole);
  return 0;
}
