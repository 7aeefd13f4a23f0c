// Channel names, default rates and validation of the telemetry configuration.
#include "adpilot/telemetry/config.hpp"

#include <cmath>
#include <set>

namespace adpilot::telemetry {

const char* to_string(Output channel) {
  switch (channel) {
    case Output::kVehicleState:
      return "vehicle_state";
    case Output::kActuatorCommand:
      return "actuator_command";
    case Output::kAdpStatus:
      return "adp_status";
    case Output::kGapStatus:
      return "gap_status";
    case Output::kHealth:
      return "health";
  }
  return "?";
}

const char* to_string(Input channel) {
  switch (channel) {
    case Input::kNeighbours:
      return "neighbours";
    case Input::kCommand:
      return "command";
    case Input::kDepth:
      return "depth";
    case Input::kLeader:
      return "leader";
  }
  return "?";
}

const char* default_channel_name(Output channel) {
  switch (channel) {
    case Output::kVehicleState:
      return "ADPILOT_STATE";
    case Output::kActuatorCommand:
      return "ADPILOT_ACTUATOR";
    case Output::kAdpStatus:
      return "ADPILOT_ADP";
    case Output::kGapStatus:
      return "ADPILOT_GAP";
    case Output::kHealth:
      return "ADPILOT_HEALTH";
  }
  return "";
}

const char* default_channel_name(Input channel) {
  switch (channel) {
    case Input::kNeighbours:
      return "ADPILOT_NEIGHBOURS";
    case Input::kCommand:
      return "ADPILOT_COMMAND";
    case Input::kDepth:
      return "ADPILOT_DEPTH";
    case Input::kLeader:
      return "ADPILOT_LEADER";
  }
  return "";
}

double default_rate_hz(Output channel) {
  switch (channel) {
    case Output::kVehicleState:
    case Output::kActuatorCommand:
      return 50.0;
    case Output::kAdpStatus:
      return 10.0;
    case Output::kGapStatus:
      return 20.0;
    case Output::kHealth:
      return 2.0;
  }
  return 0.0;
}

std::array<OutputChannelConfig, kOutputCount> TelemetryConfig::default_outputs() {
  std::array<OutputChannelConfig, kOutputCount> outputs;
  for (std::size_t i = 0; i < kOutputCount; ++i) {
    const auto channel = static_cast<Output>(i);
    outputs[i] = {default_channel_name(channel), default_rate_hz(channel), true};
  }
  return outputs;
}

std::array<std::string, kInputCount> TelemetryConfig::default_inputs() {
  std::array<std::string, kInputCount> inputs;
  for (std::size_t i = 0; i < kInputCount; ++i) {
    inputs[i] = default_channel_name(static_cast<Input>(i));
  }
  return inputs;
}

namespace {

// LCM subscribes by (anchored) regular expression: keep names to characters that match only
// themselves.
std::string check_channel_name(const std::string& field, const std::string& name) {
  if (name.empty() || name.size() > kMaxChannelNameLength) {
    return field + ": channel name must have 1.." + std::to_string(kMaxChannelNameLength) +
           " characters, got '" + name + "'";
  }
  for (const char c : name) {
    const bool ok =
        (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) {
      return field + ": channel name may only use [A-Za-z0-9_], got '" + name + "'";
    }
  }
  return "";
}

std::string check_positive(const std::string& field, double value) {
  if (!std::isfinite(value) || value <= 0.0) {
    return field + " must be finite and > 0";
  }
  return "";
}

}  // namespace

std::string validate(const TelemetryConfig& config) {
  if (config.url.empty()) {
    return "telemetry.url must not be empty (LCM's default is " + std::string(kDefaultUrl) + ")";
  }
  std::set<std::string> names;
  for (std::size_t i = 0; i < kOutputCount; ++i) {
    const auto& out = config.outputs[i];
    const std::string field = std::string("telemetry.outputs.") + to_string(static_cast<Output>(i));
    if (auto e = check_channel_name(field, out.name); !e.empty()) {
      return e;
    }
    if (!std::isfinite(out.max_rate_hz) || out.max_rate_hz < 0.0 || out.max_rate_hz > 1.0e6) {
      return field + ".max_rate_hz must be in [0, 1e6] (0 = no limit)";
    }
    if (!names.insert(out.name).second) {
      return field + ": channel name '" + out.name + "' is used twice";
    }
  }
  for (std::size_t i = 0; i < kInputCount; ++i) {
    const std::string field = std::string("telemetry.inputs.") + to_string(static_cast<Input>(i));
    if (auto e = check_channel_name(field, config.inputs[i]); !e.empty()) {
      return e;
    }
    if (!names.insert(config.inputs[i]).second) {
      return field + ": channel name '" + config.inputs[i] + "' is used twice";
    }
  }
  const InboundLimits& l = config.limits;
  if (l.lane_count < 1 || l.lane_count > 127) {
    return "telemetry.limits.lane_count must be in 1..127";
  }
  for (const auto& [field, value] :
       {std::pair<const char*, double>{"max_abs_position_m", l.max_abs_position_m},
        {"max_abs_speed_mps", l.max_abs_speed_mps},
        {"max_abs_accel_mps2", l.max_abs_accel_mps2},
        {"max_depth_range_m", l.max_depth_range_m},
        {"max_age_us_neighbours", static_cast<double>(l.max_age_us_neighbours)},
        {"max_age_us_command", static_cast<double>(l.max_age_us_command)},
        {"max_age_us_depth", static_cast<double>(l.max_age_us_depth)},
        {"max_age_us_leader", static_cast<double>(l.max_age_us_leader)},
        {"max_future_us", static_cast<double>(l.max_future_us)}}) {
    if (auto e = check_positive(std::string("telemetry.limits.") + field, value); !e.empty()) {
      return e;
    }
  }
  if (config.handle_batch < 1) {
    return "telemetry.handle_batch must be >= 1";
  }
  for (std::size_t i = 0; i < kInputCount; ++i) {
    const double r = l.max_rate_hz[i];
    if (!std::isfinite(r) || (r != 0.0 && (r < 1.0 || r > 1.0e6))) {
      return std::string("telemetry.limits.max_rate_hz.") + to_string(static_cast<Input>(i)) +
             " must be 0 (no limit) or in [1, 1e6]";
    }
  }
  const AuthConfig& a = config.auth;
  if (a.enabled) {
    if (a.key_file.empty()) {
      return "telemetry.auth.key_file must be set when telemetry.auth.enabled is true";
    }
    if (a.sender_ids.empty() || a.sender_ids.size() > 16) {
      return "telemetry.auth.sender_ids must list 1..16 ids when telemetry.auth.enabled is true";
    }
    std::set<std::int32_t> ids(a.sender_ids.begin(), a.sender_ids.end());
    if (ids.size() != a.sender_ids.size()) {
      return "telemetry.auth.sender_ids must be distinct";
    }
  }
  return "";
}

}  // namespace adpilot::telemetry
