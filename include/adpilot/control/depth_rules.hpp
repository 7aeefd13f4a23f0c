// The depth camera's rules (config `depth:`, the report's Figs. 16-17), on fresh readings only
// (age <= max_age_us, finite centre and left distances) and only while engaged and not manual:
// - holding a lane (keep or follow) with no other request, centre < obstacle_centre_m and
//   left > clear_left_m request a change to the left, once; a refused request (a gap) lets a
//   later reading ask again (refused());
// - once the car is in the new lane (its nearest lane is the target, which differs from the lane
//   it asked from), centre < emergency_centre_m is an emergency stop: latched until the
//   operator's ENGAGE (acknowledge()); the caller disengages and needs an ENGAGE.
#pragma once

#include <cstdint>

#include "adpilot/control/config.hpp"
#include "adpilot/safety/manoeuvre.hpp"

namespace adpilot::control {

// The newest depth_t reading (epoch µs).
struct DepthReading {
  bool valid = false;
  std::int64_t utime_us = 0;
  double centre_m = 0.0, left_m = 0.0, right_m = 0.0;
};

class DepthRules {
 public:
  explicit DepthRules(const DepthConfig& config) noexcept : config_(config) {}

  struct Context {
    std::int64_t now_epoch_us = 0;
    bool active = false;  // engaged and not driven by hand
    safety::Phase phase = safety::Phase::kKeepLane;
    int target_lane = -1;   // the manoeuvre's target lane
    int current_lane = -1;  // the lane nearest the car, -1 unknown
  };
  struct Result {
    safety::Request request = safety::Request::kNone;  // the request, or the rule's change
    bool change_requested = false;  // the rule asked for the change to the left this tick
    bool emergency_stop = false;    // the rule stopped the car this tick
  };

  // One tick on `reading` with this tick's `request` from the operator. RT-safe.
  Result step(const DepthReading& reading, const Context& c, safety::Request request) noexcept;
  // The manoeuvre did not take the rule's change (refused, not waiting).
  void refused() noexcept { change_requested_ = false; }
  // The operator's ENGAGE: the emergency stop has been seen.
  void acknowledge() noexcept { emergency_stop_ = false; }
  bool emergency_stop() const noexcept { return emergency_stop_; }

 private:
  DepthConfig config_;
  bool change_requested_ = false;  // the rule's change is under way or done
  int origin_lane_ = -1;
  bool emergency_stop_ = false;
};

}  // namespace adpilot::control
