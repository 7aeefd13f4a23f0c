// Validation of inbound LCM messages before the core sees them: every number finite and in
// range, enumerations known, ids known, and fresh by utime. LCM has no authentication (any local
// process can publish with ttl=0), so this is the daemon's only filter: a rejected message is
// counted and dropped, never partially used. Pure functions; real-time safe.
#pragma once

#include <cstddef>
#include <cstdint>

#include "adpilot/telemetry/config.hpp"
#include "adpilot/telemetry/messages.hpp"

namespace adpilot::telemetry {

enum class Reject : std::uint8_t {
  kNone,         // accepted
  kUndecodable,  // wrong fingerprint or size (another type, another schema version)
  kQueueFull,    // the core did not drain fast enough
  kNotFinite,    // NaN or infinity in a field
  kOutOfRange,   // a number or count outside its limits
  kStale,        // utime older than the channel's maximum age
  kFuture,       // utime further ahead than max_future_us (clock offset)
  kUnknownId,    // sender, vehicle or target id not configured
  kUnknownCode,  // an enumeration value the schema does not define
};
inline constexpr std::size_t kRejectCount = 9;

const char* to_string(Reject reason);

// `now_us` is the receiver's clock, µs since the UNIX epoch.
Reject validate(const adpilot::neighbours_t& m, const InboundLimits& limits,
                std::int64_t now_us) noexcept;
Reject validate(const adpilot::operator_command_t& m, const InboundLimits& limits,
                std::int64_t now_us) noexcept;
Reject validate(const adpilot::depth_t& m, const InboundLimits& limits,
                std::int64_t now_us) noexcept;
Reject validate(const adpilot::leader_t& m, const InboundLimits& limits,
                std::int64_t now_us) noexcept;

// kStale, kFuture or kNone for a message stamped `utime_us`.
Reject check_age(std::int64_t utime_us, std::int64_t now_us, std::int64_t max_age_us,
                 std::int64_t max_future_us) noexcept;

}  // namespace adpilot::telemetry
