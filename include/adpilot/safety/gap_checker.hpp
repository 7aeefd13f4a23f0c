// The lane-change gap checker of the report's inequalities (4) (§2.1.2, Fig. 2):
//   x_AV <= x_LC - S_LC,   x_AV >= x_FC + S_FC,   x_AV <= x_LT - S_LT,   x_AV >= x_FT + S_FT,
// with the safe distances S_i = L + h·v_i, i in {LT, FT, LC, FC}. Evaluated every tick.
//
// Decisions the report leaves open, taken here:
// - Positions are along-road (s coordinate, m) of the front bumper, as in neighbour_t; speeds are
//   along-road, m/s. S_i uses the neighbour's own speed v_i (as the report writes it), with a
//   negative (reversing) speed counted as 0 so that S_i never drops below L.
// - An absent vehicle imposes no constraint (its slot is kAbsent and counts as safe).
// - Stale data counts as unsafe: a slot whose vehicle's measurement is older than max_age_us (or
//   further than max_future_us in the future, or non-finite) is kStale; and when the neighbour
//   list itself is stale, absence can no longer be trusted, so every slot is kStale.
// - margin_m = gap - S_i with the signed gap x_L - x_AV for leaders and x_AV - x_F for followers
//   (equal to gap_status_t's |gap| - S_i whenever the vehicle is on its own side); negative =
//   the inequality fails. A margin of exactly 0 satisfies (4).
// - The slots are filled from a neighbour table by classify(): in each lane the nearest vehicle
//   at or ahead of the AV is the leader, the nearest one behind it the follower (a vehicle level
//   with the AV is a leader at gap 0, hence unsafe). Ordering uses the last reported positions
//   (no extrapolation); a vehicle with a non-finite position in a lane of interest takes both of
//   that lane's slots, so the lane reads as stale.
//
// Everything here is real-time safe: no allocation, no exceptions, no I/O.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace adpilot::safety {

// Slot indices; equal to gap_status_t's NEIGHBOUR_* so arrays copy across one to one.
enum class Slot : std::uint8_t {
  kLT = 0,  // leader in the target lane
  kFT = 1,  // follower in the target lane
  kLC = 2,  // leader in the current (origin) lane
  kFC = 3,  // follower in the current (origin) lane
};
inline constexpr std::size_t kSlotCount = 4;
const char* to_string(Slot slot) noexcept;
constexpr std::size_t index(Slot slot) noexcept {
  return static_cast<std::size_t>(slot);
}
constexpr bool is_leader(Slot slot) noexcept {
  return slot == Slot::kLT || slot == Slot::kLC;
}

enum class SlotState : std::uint8_t {
  kAbsent,  // no vehicle: no constraint
  kSafe,    // present and its inequality of (4) holds
  kUnsafe,  // present and its inequality of (4) fails
  kStale,   // data too old, from the future or non-finite: unsafe
};
const char* to_string(SlotState state) noexcept;

struct GapConfig {
  double headway_s = 0.5;             // h in S_i = L + h·v_i; [0, 10] s
  double standstill_m = 0.5;          // L, "length of vehicle"; (0, 100] m (the car body is 0.5 m)
  std::int64_t max_age_us = 200'000;  // neighbour data older than this is stale; (0, 10 s]
  std::int64_t max_future_us = 100'000;  // allowed clock offset between hosts; [0, 10 s]
  // A neighbour track not refreshed for this long is forgotten (neighbour_tracks.hpp); until
  // then a stale track keeps its slot unsafe. [max_age_us, 60 s]
  std::int64_t forget_after_us = 2'000'000;
};

// Empty when valid, else a message naming the first offending field (prefixed by `prefix`, e.g.
// "safety.") and its allowed range. Not real-time (builds a string): call at start-up.
std::string validate(const GapConfig& config, const std::string& prefix = "");

// The safe distance S = L + h·max(v, 0) of the report (m).
double safe_distance_m(const GapConfig& config, double speed_mps) noexcept;

// One vehicle in a slot, as classify() picks it from the neighbour table.
struct SlotVehicle {
  bool present = false;
  std::int32_t vehicle_id = -1;
  std::int64_t utime_us = 0;  // measurement time, same clock as GapInput::now_us
  double position_m = 0.0;
  double speed_mps = 0.0;
};

struct GapInput {
  std::int64_t now_us = 0;      // the tick's time, same clock as the utimes
  double ego_position_m = 0.0;  // x_AV
  double ego_speed_mps = 0.0;
  bool ego_valid = false;          // the estimator vouches for position and speed
  std::int64_t list_utime_us = 0;  // when the neighbour list (who is there) was last reported
  std::array<SlotVehicle, kSlotCount> slots{};
};

struct SlotStatus {
  SlotState state = SlotState::kAbsent;
  std::int32_t vehicle_id = -1;
  double position_m = 0.0;
  double speed_mps = 0.0;
  double safe_distance_m = 0.0;  // S_i (0 when absent)
  double margin_m = 0.0;         // gap - S_i (0 when absent or stale)
  bool present() const noexcept { return state != SlotState::kAbsent; }
  // Absent or satisfied: imposes nothing / holds.
  bool ok() const noexcept { return state == SlotState::kAbsent || state == SlotState::kSafe; }
};

// Everything gap_status_t carries, filled in place every tick.
struct GapStatus {
  std::int64_t utime_us = 0;
  double ego_position_m = 0.0;
  double ego_speed_mps = 0.0;
  double headway_s = 0.0;
  double standstill_m = 0.0;
  int current_lane = -1;  // the lane LC / FC were taken from (set by the caller of classify)
  int target_lane = -1;   // the lane LT / FT were taken from; -1: none
  std::array<SlotStatus, kSlotCount> slots{};
  bool ego_valid = false;
  bool list_stale = true;          // the neighbour list is too old (all slots stale)
  bool any_stale = true;           // some slot is stale
  bool current_lane_safe = false;  // LC and FC ok, ego valid
  bool target_lane_safe = false;   // LT and FT ok, ego valid
  bool safe = false;               // all four inequalities of (4) hold (absent = hold)
  // The smallest margin over present, non-stale slots (+inf when none) and its slot.
  double min_margin_m = 0.0;
  Slot min_margin_slot = Slot::kLT;
  // The interval of AV positions that satisfies (4) with the present, non-stale vehicles:
  // [max over followers (x_F + S_F), min over leaders (x_L - S_L)]; ±inf when unbounded.
  double window_min_m = 0.0;
  double window_max_m = 0.0;

  const SlotStatus& slot(Slot s) const noexcept { return slots[index(s)]; }
};

// Evaluates (4) for one tick. Real-time safe.
void check_gaps(const GapConfig& config, const GapInput& input, GapStatus& status) noexcept;

// --- Neighbour table → slots ---------------------------------------------------------------

// One surrounding vehicle as neighbour_t reports it.
struct Neighbour {
  std::int32_t vehicle_id = -1;
  int lane = 0;               // 0 = rightmost
  std::int64_t utime_us = 0;  // measurement time
  double position_m = 0.0;    // along-road, front bumper
  double speed_mps = 0.0;
};

inline constexpr std::size_t kMaxNeighbours = 16;

// The daemon's merged view of the neighbours (from V2V and roadside units), fixed size.
struct NeighbourTable {
  std::array<Neighbour, kMaxNeighbours> vehicles{};
  std::size_t count = 0;           // entries [0, count) are valid; clamped to kMaxNeighbours
  std::int64_t list_utime_us = 0;  // when the set of present vehicles was last reported
};

// Picks LC / FC from `current_lane` and LT / FT from `target_lane` (target_lane < 0: none, so
// LT and FT are absent). Real-time safe.
void classify(const NeighbourTable& table, double ego_position_m, int current_lane, int target_lane,
              std::array<SlotVehicle, kSlotCount>& slots) noexcept;

}  // namespace adpilot::safety
