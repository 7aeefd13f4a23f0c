// The gap checker of inequalities (4) and the neighbour-table → slot classification.
#include "adpilot/safety/gap_checker.hpp"

#include <cmath>
#include <limits>

namespace adpilot::safety {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::int64_t kTenSecondsUs = 10'000'000;

bool fresh(std::int64_t utime_us, std::int64_t now_us, const GapConfig& config) noexcept {
  const std::int64_t age_us = now_us - utime_us;
  return age_us <= config.max_age_us && age_us >= -config.max_future_us;
}

std::string range_message(const std::string& prefix, const char* field, const char* range,
                          double value) {
  return prefix + field + " must be in " + range + ", got " + std::to_string(value);
}

}  // namespace

const char* to_string(Slot slot) noexcept {
  switch (slot) {
    case Slot::kLT:
      return "LT";
    case Slot::kFT:
      return "FT";
    case Slot::kLC:
      return "LC";
    case Slot::kFC:
      return "FC";
  }
  return "unknown";
}

const char* to_string(SlotState state) noexcept {
  switch (state) {
    case SlotState::kAbsent:
      return "absent";
    case SlotState::kSafe:
      return "safe";
    case SlotState::kUnsafe:
      return "unsafe";
    case SlotState::kStale:
      return "stale";
  }
  return "unknown";
}

std::string validate(const GapConfig& c, const std::string& prefix) {
  if (!std::isfinite(c.headway_s) || c.headway_s < 0.0 || c.headway_s > 10.0) {
    return range_message(prefix, "headway_s", "[0, 10] s", c.headway_s);
  }
  if (!std::isfinite(c.standstill_m) || c.standstill_m <= 0.0 || c.standstill_m > 100.0) {
    return range_message(prefix, "standstill_m", "(0, 100] m", c.standstill_m);
  }
  if (c.max_age_us <= 0 || c.max_age_us > kTenSecondsUs) {
    return range_message(prefix, "max_age_us", "(0, 10000000] us",
                         static_cast<double>(c.max_age_us));
  }
  if (c.max_future_us < 0 || c.max_future_us > kTenSecondsUs) {
    return range_message(prefix, "max_future_us", "[0, 10000000] us",
                         static_cast<double>(c.max_future_us));
  }
  if (c.forget_after_us < c.max_age_us || c.forget_after_us > 60'000'000) {
    return range_message(prefix, "forget_after_us", "[max_age_us, 60000000] us",
                         static_cast<double>(c.forget_after_us));
  }
  return {};
}

double safe_distance_m(const GapConfig& config, double speed_mps) noexcept {
  return config.standstill_m + config.headway_s * (speed_mps > 0.0 ? speed_mps : 0.0);
}

void check_gaps(const GapConfig& config, const GapInput& in, GapStatus& st) noexcept {
  st.utime_us = in.now_us;
  st.ego_position_m = in.ego_position_m;
  st.ego_speed_mps = in.ego_speed_mps;
  st.headway_s = config.headway_s;
  st.standstill_m = config.standstill_m;
  st.ego_valid =
      in.ego_valid && std::isfinite(in.ego_position_m) && std::isfinite(in.ego_speed_mps);
  st.list_stale = !fresh(in.list_utime_us, in.now_us, config);
  st.any_stale = st.list_stale;
  st.min_margin_m = kInf;
  st.min_margin_slot = Slot::kLT;
  st.window_min_m = -kInf;
  st.window_max_m = kInf;

  for (std::size_t i = 0; i < kSlotCount; ++i) {
    const Slot slot = static_cast<Slot>(i);
    const SlotVehicle& v = in.slots[i];
    SlotStatus& s = st.slots[i];
    s = SlotStatus{};
    if (!v.present) {
      // Absent imposes no constraint, but only a fresh list can say a slot is empty.
      s.state = st.list_stale ? SlotState::kStale : SlotState::kAbsent;
      continue;
    }
    s.vehicle_id = v.vehicle_id;
    s.position_m = v.position_m;
    s.speed_mps = v.speed_mps;
    const bool finite = std::isfinite(v.position_m) && std::isfinite(v.speed_mps);
    if (st.list_stale || !finite || !fresh(v.utime_us, in.now_us, config)) {
      s.state = SlotState::kStale;
      st.any_stale = true;
      continue;
    }
    s.safe_distance_m = safe_distance_m(config, v.speed_mps);
    // Ineq. (4): leaders need x_AV <= x_L - S_L, followers x_AV >= x_F + S_F.
    if (is_leader(slot)) {
      s.margin_m = (v.position_m - in.ego_position_m) - s.safe_distance_m;
      const double bound = v.position_m - s.safe_distance_m;
      st.window_max_m = bound < st.window_max_m ? bound : st.window_max_m;
    } else {
      s.margin_m = (in.ego_position_m - v.position_m) - s.safe_distance_m;
      const double bound = v.position_m + s.safe_distance_m;
      st.window_min_m = bound > st.window_min_m ? bound : st.window_min_m;
    }
    if (!st.ego_valid) {
      // Without a trusted x_AV no inequality can be shown to hold.
      s.state = SlotState::kUnsafe;
    } else {
      s.state = s.margin_m >= 0.0 ? SlotState::kSafe : SlotState::kUnsafe;
    }
    if (s.margin_m < st.min_margin_m) {
      st.min_margin_m = s.margin_m;
      st.min_margin_slot = slot;
    }
  }
  st.current_lane_safe = st.ego_valid && st.slot(Slot::kLC).ok() && st.slot(Slot::kFC).ok();
  st.target_lane_safe = st.ego_valid && st.slot(Slot::kLT).ok() && st.slot(Slot::kFT).ok();
  st.safe = st.current_lane_safe && st.target_lane_safe;
}

void classify(const NeighbourTable& table, double ego_position_m, int current_lane, int target_lane,
              std::array<SlotVehicle, kSlotCount>& slots) noexcept {
  for (SlotVehicle& s : slots) {
    s = SlotVehicle{};
  }
  const std::size_t n = table.count < kMaxNeighbours ? table.count : kMaxNeighbours;
  // A lane's slots once a non-finite vehicle has poisoned them (it then holds both).
  bool poisoned[2] = {false, false};  // [0] current lane, [1] target lane
  for (std::size_t i = 0; i < n; ++i) {
    const Neighbour& v = table.vehicles[i];
    int which = -1;
    if (v.lane == current_lane) {
      which = 0;
    } else if (target_lane >= 0 && v.lane == target_lane) {
      which = 1;
    }
    if (which < 0 || poisoned[which]) {
      continue;
    }
    SlotVehicle& leader = slots[index(which == 0 ? Slot::kLC : Slot::kLT)];
    SlotVehicle& follower = slots[index(which == 0 ? Slot::kFC : Slot::kFT)];
    const SlotVehicle candidate{true, v.vehicle_id, v.utime_us, v.position_m, v.speed_mps};
    if (!std::isfinite(v.position_m)) {
      leader = candidate;
      follower = candidate;
      poisoned[which] = true;
      continue;
    }
    if (v.position_m >= ego_position_m) {
      if (!leader.present || v.position_m < leader.position_m) {
        leader = candidate;
      }
    } else if (!follower.present || v.position_m > follower.position_m) {
      follower = candidate;
    }
  }
}

}  // namespace adpilot::safety
