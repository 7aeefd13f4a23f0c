// Synthetic telemetry for checking the tool chain end to end (lcm-spy, lcm-logger, the CSV and
// plot tools) without a car: a car on a three-lane road changing lanes every 10 s, an ADP
// learner whose ‖ΔP‖ shrinks geometrically, a gap checker whose margins open and close, and a
// health report. Deterministic in time; real-time safe.
#pragma once

#include <cstdint>

#include "adpilot/telemetry/messages.hpp"

namespace adpilot::telemetry {

struct DemoFrame {
  adpilot::vehicle_state_t state{};
  adpilot::actuator_command_t actuator{};
  adpilot::adp_status_t adp{};
  adpilot::gap_status_t gap{};
  adpilot::health_t health{};
};

// Fills every message for time `t_s` since the start of the demo; `utime_us` is stamped on all.
void fill_demo_frame(double t_s, std::int64_t utime_us, std::int64_t tick,
                     DemoFrame* frame) noexcept;

}  // namespace adpilot::telemetry
