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
  // Per input channel (by index(Input)): messages per second a channel may carry before the
  // excess is dropped (token bucket, burst max(16, rate / 4)). Neighbours, depth and leader
  // messages over the limit are dropped before decoding; commands are never dropped for rate:
  // their limit only raises the flood flag (docs/authentication.md, "Floods"). 0 = no limit
  // (the default of a configuration with a `sim:` section: a simulator outruns the wall clock).
  std::array<double, kInputCount> max_rate_hz{500.0, 100.0, 500.0, 500.0};
};

// Authentication of inbound messages (docs/authentication.md). When enabled, ENGAGE, lane-change
// and SET_MODE commands must come in a valid auth_t envelope; leader_t / neighbours_t too when
// require_leader / require_neighbours.
struct AuthConfig {
  bool enabled = false;
  std::string key_file;                  // 32 raw bytes or 64 hex digits, mode 0600/0400
  std::vector<std::int32_t> sender_ids;  // who may sign (operator stations, cars, roadside units)
  bool require_leader = false;
  bool require_neighbours = false;
  // STOP and DISENGAGE only make the car safer: accept them unsigned (default) or not.
  bool accept_unauthenticated_stop = true;
};

struct TelemetryConfig {
  std::string url = kDefaultUrl;
  std::array<OutputChannelConfig, kOutputCount> outputs = default_outputs();
  std::array<std::string, kInputCount> inputs = default_inputs();
  InboundLimits limits;
  AuthConfig auth;
  // Inbound messages the telemetry thread dispatches per wake-up before it services the
  // outbound slots again (LCM's handleTimeout(0) dispatches one message per call).
  int handle_batch = 16;

  static std::array<OutputChannelConfig, kOutputCount> default_outputs();
  static std::array<std::string, kInputCount> default_inputs();
};

// Empty when valid, else a message naming the first offending field: URL non-empty; channel
// names 1..63 characters of [A-Za-z0-9_] (LCM subscribes by regular expression) and all distinct;
// rates finite and >= 0; limits finite and positive; lane_count 1..127; handle_batch >= 1;
// input max_rate_hz 0 or in [1, 1e6]; with auth enabled a key_file and 1..16 distinct sender_ids.
// The key file itself is read (and its permissions checked) when the Inbound is constructed.
std::string validate(const TelemetryConfig& config);

}  // namespace adpilot::telemetry
