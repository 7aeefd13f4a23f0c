// Plausibility of Marvelmind position fixes before they reach the pose filter.
//
// A fix can carry a valid CRC and still be absurd: a beacon map that was re-built, a hedgehog
// reporting its overflow value, a spoofed or corrupted stream. The filter's chi-square gate
// (estimation/pose_filter.hpp) refuses single outliers, but after a run of refused fixes it
// re-initialises at the sensor's position: a fix 2000 km away then becomes the car's position
// and the lateral error −2e6 m saturates the steering. This check sits in front of the filter
// and decides from the fixes alone, with coarse physical limits that no real fix violates:
//   - in the map: x in map_x_m, y in map_y_m (the beacons' area, from the configuration);
//   - reachable: |p_k − p_{k−1}| <= max_jump_m + max_speed_mps·|t_k − t_{k−1}| against the
//     previous fix that was in the map (so one absurd fix does not hide the next good one, and
//     a car that really was carried elsewhere is accepted again after its first fix there).
// An implausible fix is dropped (never given to the filter) and starts the fault: the fault
// stays active until no implausible fix has been seen for hold_us. The controller neutralises
// the outputs while it is active (FAULT_IMPLAUSIBLE_POSITION) and a filter re-initialisation
// never re-engages by itself (control/controller.cpp).
//
// Real-time safe: no allocation, no exceptions, no I/O.
#pragma once

#include <cstdint>
#include <string>

namespace adpilot::safety {

struct PlausibilityConfig {
  double map_x_min_m = -50.0, map_x_max_m = 50.0;  // the area fixes may come from
  double map_y_min_m = -50.0, map_y_max_m = 50.0;
  double max_speed_mps = 2.0;  // fastest the car can move between two fixes (TRX-4: 0.5 m/s)
  double max_jump_m = 0.5;     // plus noise and multipath between two fixes
  double off_road_m = 0.5;     // the estimate this far outside the road's outer edges: a fault
  std::int64_t hold_us = 1'000'000;  // plausible this long before the fault clears
};

// "" when valid, else "prefix.key: what, allowed range".
std::string validate(const PlausibilityConfig& config, const std::string& prefix = "");

enum class FixVerdict : std::uint8_t {
  kPlausible = 0,
  kOutsideMap = 1,   // not finite, or outside map_x_m / map_y_m
  kUnreachable = 2,  // too far from the previous fix for the time between them
};
const char* to_string(FixVerdict v) noexcept;

struct PlausibilityCounters {
  std::uint64_t plausible = 0, outside_map = 0, unreachable = 0;
};

class FixPlausibility {
 public:
  explicit FixPlausibility(const PlausibilityConfig& config) noexcept : config_(config) {}

  // Judges one fix (host time utime_us, map position in m). Only kPlausible fixes may be given
  // to the filter.
  FixVerdict check(std::int64_t utime_us, double x_m, double y_m) noexcept;

  // The fault at host time now_us: an implausible fix less than hold_us ago.
  bool fault(std::int64_t now_us) const noexcept {
    return last_implausible_us_ != kNever && now_us - last_implausible_us_ < config_.hold_us;
  }
  FixVerdict last_verdict() const noexcept { return last_verdict_; }
  const PlausibilityCounters& counters() const noexcept { return counters_; }

 private:
  static constexpr std::int64_t kNever = INT64_MIN;
  PlausibilityConfig config_;
  bool have_previous_ = false;
  std::int64_t previous_us_ = 0;
  double previous_x_m_ = 0.0, previous_y_m_ = 0.0;
  std::int64_t last_implausible_us_ = kNever;
  FixVerdict last_verdict_ = FixVerdict::kPlausible;
  PlausibilityCounters counters_;
};

}  // namespace adpilot::safety
