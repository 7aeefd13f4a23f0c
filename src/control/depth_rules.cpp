// The depth camera's rules, Figs. 16-17 (control/depth_rules.hpp).
#include "adpilot/control/depth_rules.hpp"

#include <cmath>

namespace adpilot::control {

DepthRules::Result DepthRules::step(const DepthReading& reading, const Context& c,
                                    safety::Request request) noexcept {
  Result r;
  r.request = request;
  const bool fresh = config_.enabled && reading.valid &&
                     c.now_epoch_us - reading.utime_us <= config_.max_age_us &&
                     std::isfinite(reading.centre_m) && std::isfinite(reading.left_m);
  if (!fresh || !c.active) {
    return r;
  }
  const bool holding = c.phase == safety::Phase::kKeepLane || c.phase == safety::Phase::kFollowLane;
  if (!change_requested_ && holding && request == safety::Request::kNone &&
      reading.centre_m < config_.obstacle_centre_m && reading.left_m > config_.clear_left_m) {
    r.change_requested = true;
    change_requested_ = true;
    origin_lane_ = c.target_lane;
    r.request = safety::Request::kChangeLeft;
    return r;
  }
  if (change_requested_ && c.target_lane != origin_lane_ && c.current_lane == c.target_lane &&
      reading.centre_m < config_.emergency_centre_m) {
    emergency_stop_ = true;
    r.emergency_stop = true;
  }
  return r;
}

}  // namespace adpilot::control
