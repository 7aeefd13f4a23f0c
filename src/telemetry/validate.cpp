// Checks on inbound messages: finite, in range, known codes and ids, fresh by utime.
#include "adpilot/telemetry/validate.hpp"

#include <algorithm>
#include <cmath>

#include "adpilot/math/constants.hpp"

namespace adpilot::telemetry {

const char* to_string(Reject reason) {
  switch (reason) {
    case Reject::kNone:
      return "accepted";
    case Reject::kUndecodable:
      return "undecodable";
    case Reject::kQueueFull:
      return "queue full";
    case Reject::kNotFinite:
      return "not finite";
    case Reject::kOutOfRange:
      return "out of range";
    case Reject::kStale:
      return "stale";
    case Reject::kFuture:
      return "from the future";
    case Reject::kUnknownId:
      return "unknown id";
    case Reject::kUnknownCode:
      return "unknown code";
    case Reject::kTrailing:
      return "trailing bytes";
    case Reject::kUnauthenticated:
      return "unauthenticated";
    case Reject::kBadMac:
      return "bad MAC";
    case Reject::kUnknownSigner:
      return "unknown signer";
    case Reject::kReplay:
      return "replayed counter";
    case Reject::kRateLimited:
      return "rate limited";
  }
  return "?";
}

Reject check_age(std::int64_t utime_us, std::int64_t now_us, std::int64_t max_age_us,
                 std::int64_t max_future_us) noexcept {
  // Unsigned differences: no signed overflow for any pair of utimes.
  if (utime_us > now_us) {
    return (static_cast<std::uint64_t>(utime_us) - static_cast<std::uint64_t>(now_us) >
            static_cast<std::uint64_t>(max_future_us))
               ? Reject::kFuture
               : Reject::kNone;
  }
  return (static_cast<std::uint64_t>(now_us) - static_cast<std::uint64_t>(utime_us) >
          static_cast<std::uint64_t>(max_age_us))
             ? Reject::kStale
             : Reject::kNone;
}

namespace {

// Headings may be unwrapped by the sender, but not without bound.
constexpr double kMaxAbsYawRad = 4.0 * math::kPi;
// A car cannot turn faster than ~10 rad/s, nor follow a path tighter than 0.01 m radius.
constexpr double kMaxAbsYawRateRadps = 10.0;
constexpr double kMaxAbsCurvature1pm = 100.0;

bool finite_all(std::initializer_list<double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

bool within(double value, double max_abs) {
  return std::fabs(value) <= max_abs;
}

bool known(const std::vector<std::int32_t>& ids, std::int32_t id) {
  return std::find(ids.begin(), ids.end(), id) != ids.end();
}

bool lane_ok(std::int8_t lane, const InboundLimits& l) {
  return lane >= 0 && lane < l.lane_count;
}

}  // namespace

Reject validate(const adpilot::neighbours_t& m, const InboundLimits& l,
                std::int64_t now_us) noexcept {
  if (m.source != adpilot::neighbours_t::SOURCE_V2V &&
      m.source != adpilot::neighbours_t::SOURCE_ROADSIDE) {
    return Reject::kUnknownCode;
  }
  const bool sender_known = m.source == adpilot::neighbours_t::SOURCE_V2V
                                ? known(l.known_vehicle_ids, m.sender_id)
                                : known(l.known_roadside_ids, m.sender_id);
  if (!sender_known) {
    return Reject::kUnknownId;
  }
  constexpr int kMaxEntries = static_cast<int>(sizeof(m.vehicles) / sizeof(m.vehicles[0]));
  if (m.count < 0 || m.count > kMaxEntries) {
    return Reject::kOutOfRange;
  }
  if (const Reject r = check_age(m.utime, now_us, l.max_age_us_neighbours, l.max_future_us);
      r != Reject::kNone) {
    return r;
  }
  for (int i = 0; i < m.count; ++i) {
    const adpilot::neighbour_t& n = m.vehicles[i];
    if (!finite_all({n.position_m, n.speed_mps})) {
      return Reject::kNotFinite;
    }
    if (!known(l.known_vehicle_ids, n.vehicle_id)) {
      return Reject::kUnknownId;
    }
    if (!lane_ok(n.lane, l) || !within(n.position_m, l.max_abs_position_m) ||
        !within(n.speed_mps, l.max_abs_speed_mps)) {
      return Reject::kOutOfRange;
    }
    if (const Reject r = check_age(n.utime, now_us, l.max_age_us_neighbours, l.max_future_us);
        r != Reject::kNone) {
      return r;
    }
  }
  return Reject::kNone;
}

bool is_safe_command(const adpilot::operator_command_t& m) noexcept {
  using C = adpilot::operator_command_t;
  return m.command == C::COMMAND_STOP || m.command == C::COMMAND_DISENGAGE;
}

Reject check_command_fields(const adpilot::operator_command_t& m, const InboundLimits& l) noexcept {
  using C = adpilot::operator_command_t;
  if (m.target_vehicle_id != l.own_vehicle_id) {
    return Reject::kUnknownId;
  }
  if (m.command < C::COMMAND_ENGAGE || m.command > C::COMMAND_HEARTBEAT) {
    return Reject::kUnknownCode;
  }
  if (m.command == C::COMMAND_SET_MODE && (m.mode < C::MODE_LANE_KEEP || m.mode > C::MODE_LEARN)) {
    return Reject::kUnknownCode;
  }
  return Reject::kNone;
}

Reject validate(const adpilot::operator_command_t& m, const InboundLimits& l,
                std::int64_t now_us) noexcept {
  if (const Reject r = check_command_fields(m, l); r != Reject::kNone) {
    return r;
  }
  if (is_safe_command(m)) {
    return Reject::kNone;  // whatever its utime: it can only make the car safer
  }
  return check_age(m.utime, now_us, l.max_age_us_command, l.max_future_us);
}

Reject validate(const adpilot::depth_t& m, const InboundLimits& l, std::int64_t now_us) noexcept {
  if (!finite_all({m.centre_m, m.left_m, m.right_m, m.max_range_m})) {
    return Reject::kNotFinite;
  }
  if (m.max_range_m <= 0.0f || m.max_range_m > l.max_depth_range_m) {
    return Reject::kOutOfRange;
  }
  for (const float d : {m.centre_m, m.left_m, m.right_m}) {
    if (d < 0.0f || d > m.max_range_m) {
      return Reject::kOutOfRange;
    }
  }
  return check_age(m.utime, now_us, l.max_age_us_depth, l.max_future_us);
}

Reject validate(const adpilot::leader_t& m, const InboundLimits& l, std::int64_t now_us) noexcept {
  if (!finite_all({m.x_m, m.y_m, m.yaw_rad, m.position_m, m.speed_mps, m.accel_mps2,
                   m.yaw_rate_radps, m.curvature_1pm})) {
    return Reject::kNotFinite;
  }
  if (!known(l.known_vehicle_ids, m.vehicle_id)) {
    return Reject::kUnknownId;
  }
  if (!lane_ok(m.lane, l) || !within(m.x_m, l.max_abs_position_m) ||
      !within(m.y_m, l.max_abs_position_m) || !within(m.position_m, l.max_abs_position_m) ||
      !within(m.yaw_rad, kMaxAbsYawRad) || !within(m.speed_mps, l.max_abs_speed_mps) ||
      !within(m.accel_mps2, l.max_abs_accel_mps2) ||
      !within(m.yaw_rate_radps, kMaxAbsYawRateRadps) ||
      !within(m.curvature_1pm, kMaxAbsCurvature1pm)) {
    return Reject::kOutOfRange;
  }
  return check_age(m.utime, now_us, l.max_age_us_leader, l.max_future_us);
}

}  // namespace adpilot::telemetry
