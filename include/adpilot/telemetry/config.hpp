// Telemetry configuration: the LCM URL, channel names, per-channel rate limits and the limits
// inbound messages are validated against. Validated as a whole before anything starts.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/telemetry/messages.hpp"

namespace adpilot::telemetry {

struct OutputChannelConfig {
  std::string name;
  double max_rate_hz = 0.0;  // 0 = no limit; otherwise offers faster than this are refused
  bool enabled = true;
};

// What an inbound message must satisfy before the core sees it (see validate.hpp).
struct InboundLimits {
  std::int32_t own_vehicle_id = 1;                       // commands must be addressed to it
  std::vector<std::int32_t> known_vehicle_ids{2, 3, 4};  // neighbours, leader, V2V senders
  std::vector<std::int32_t> known_roadside_ids{100};     // roadside-unit senders
  int lane_count = 3;                                    // valid lanes are 0 .. lane_count-1
  double max_abs_position_m = 1.0e5;                     // along-road and map coordinates
  double max_abs_speed_mps = 40.0;
  double max_abs_accel_mps2 = 20.0;
  double max_depth_range_m = 100.0;
  // Freshness by utime against the caller's clock (µs since the UNIX epoch).
  std::int64_t max_age_us_neighbours = 200'000;
  std::int64_t max_age_us_command = 500'000;
  std::int64_t max_age_us_depth = 200'000;
  std::int64_t max_age_us_leader = 200'000;
  std::int64_t max_future_us = 100'000;  // allowed clock offset between hosts
};

struct TelemetryConfig {
  std::string url = kDefaultUrl;
  std::array<OutputChannelConfig, kOutputCount> outputs = default_outputs();
  std::array<std::string, kInputCount> inputs = default_inputs();
  InboundLimits limits;
  // Inbound messages the telemetry thread dispatches per wake-up before it services the
  // outbound slots again (LCM's handleTimeout(0) dispatches one message per call).
  int handle_batch = 16;

  static std::array<OutputChannelConfig, kOutputCount> default_outputs();
  static std::array<std::string, kInputCount> default_inputs();
};

// Empty when valid, else a message naming the first offending field: URL non-empty; channel
// names 1..63 characters of [A-Za-z0-9_] (LCM subscribes by regular expression) and all distinct;
// rates finite and >= 0; limits finite and positive; lane_count 1..127; handle_batch >= 1.
std::string validate(const TelemetryConfig& config);

}  // namespace adpilot::telemetry
