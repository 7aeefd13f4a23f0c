// The telemetry message types and channels. The types are the C++ classes lcm-gen makes from
// src/telemetry/lcm/*.lcm (package adpilot, generated into the build tree).
//
// Why the real-time loop fills the generated LCM types directly instead of our own structs:
// every schema uses fixed-size arrays and no strings, so each generated class is a trivially
// copyable aggregate of numbers (asserted below). Copying one into a slot is a memcpy, with no
// allocation and no LCM call; encoding happens later on the telemetry thread. A parallel set of
// hand-written structs would carry the same fields twice plus conversion code that can drift
// from the schema, for no gain in real-time behaviour. Only the runtime layer fills these
// types; the core layers (math model adp safety estimation actuation) never see them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "adpilot/actuator_command_t.hpp"
#include "adpilot/adp_status_t.hpp"
#include "adpilot/depth_t.hpp"
#include "adpilot/gap_status_t.hpp"
#include "adpilot/health_t.hpp"
#include "adpilot/leader_t.hpp"
#include "adpilot/neighbours_t.hpp"
#include "adpilot/operator_command_t.hpp"
#include "adpilot/vehicle_state_t.hpp"

namespace adpilot::telemetry {

// LCM's own default (lcm/lcm.c): multicast group and port, ttl=0 keeps packets on this host.
inline constexpr const char* kDefaultUrl = "udpm://239.255.76.67:7667?ttl=0";
// LCM_MAX_CHANNEL_NAME_LENGTH in lcm/lcm.h.
inline constexpr std::size_t kMaxChannelNameLength = 63;

// Channels adpilotd publishes, one message type each.
enum class Output : std::uint8_t {
  kVehicleState,
  kActuatorCommand,
  kAdpStatus,
  kGapStatus,
  kHealth
};
inline constexpr std::size_t kOutputCount = 5;

// Channels adpilotd subscribes to, one message type each.
enum class Input : std::uint8_t { kNeighbours, kCommand, kDepth, kLeader };
inline constexpr std::size_t kInputCount = 4;

const char* to_string(Output channel);
const char* to_string(Input channel);
const char* default_channel_name(Output channel);
const char* default_channel_name(Input channel);
double default_rate_hz(Output channel);

// Maps a message type to its channel: OutputOf<T>::value, InputOf<T>::value.
template <class T>
struct OutputOf;
template <class T>
struct InputOf;

// Every channel type must stay a fixed-size, trivially copyable aggregate (see the top comment).
template <class T, auto Channel>
struct ChannelOf {
  static_assert(std::is_trivially_copyable_v<T> && std::is_standard_layout_v<T>,
                "telemetry types must stay fixed-size: no strings or variable-length arrays");
  static constexpr auto value = Channel;
};

template <>
struct OutputOf<adpilot::vehicle_state_t>
    : ChannelOf<adpilot::vehicle_state_t, Output::kVehicleState> {};
template <>
struct OutputOf<adpilot::actuator_command_t>
    : ChannelOf<adpilot::actuator_command_t, Output::kActuatorCommand> {};
template <>
struct OutputOf<adpilot::adp_status_t> : ChannelOf<adpilot::adp_status_t, Output::kAdpStatus> {};
template <>
struct OutputOf<adpilot::gap_status_t> : ChannelOf<adpilot::gap_status_t, Output::kGapStatus> {};
template <>
struct OutputOf<adpilot::health_t> : ChannelOf<adpilot::health_t, Output::kHealth> {};
template <>
struct InputOf<adpilot::neighbours_t> : ChannelOf<adpilot::neighbours_t, Input::kNeighbours> {};
template <>
struct InputOf<adpilot::operator_command_t>
    : ChannelOf<adpilot::operator_command_t, Input::kCommand> {};
template <>
struct InputOf<adpilot::depth_t> : ChannelOf<adpilot::depth_t, Input::kDepth> {};
template <>
struct InputOf<adpilot::leader_t> : ChannelOf<adpilot::leader_t, Input::kLeader> {};

constexpr std::size_t index(Output channel) {
  return static_cast<std::size_t>(channel);
}
constexpr std::size_t index(Input channel) {
  return static_cast<std::size_t>(channel);
}

}  // namespace adpilot::telemetry
