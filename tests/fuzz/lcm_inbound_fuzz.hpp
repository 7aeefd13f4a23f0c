// The harness shared by the four inbound LCM targets: the bytes of one LCM
// message body (as an lcm_recv_buf_t carries it) go through the lcm-gen type's decode() and then
// the project's validator, exactly the two calls the daemon makes (inbound.cpp, inbound.hpp).
// Besides "no crash, no UB, no leak" (ASan + UBSan), on every input:
//  - decode() either fails or consumes exactly getEncodedSize() <= size bytes;
//  - encoding the decoded message reproduces those bytes (LCM's encoding is canonical for these
//    fixed-size types: big-endian integers, IEEE-754 bit patterns), so nothing is lost or made up;
//  - a message the validator accepts satisfies the accepted-message contract, restated here
//    independently of validate.cpp (`Accepted<T>::check`): every used number finite and within
//    the limits, codes and ids known, and fresh at the receiver's clock.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "adpilot/math/constants.hpp"
#include "adpilot/telemetry/config.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/validate.hpp"
#include "fuzz_support.hpp"

namespace adpilot::fuzz {

inline const telemetry::InboundLimits& fuzz_limits() {
  static const telemetry::InboundLimits limits;  // the daemon's defaults
  return limits;
}

inline bool fresh(std::int64_t utime_us, std::int64_t max_age_us) {
  const telemetry::InboundLimits& l = fuzz_limits();
  // kNowUs is far from the int64 limits: these sums cannot overflow.
  return utime_us >= kNowUs - max_age_us && utime_us <= kNowUs + l.max_future_us;
}

inline bool known(const std::vector<std::int32_t>& ids, std::int32_t id) {
  for (const std::int32_t k : ids) {
    if (k == id) {
      return true;
    }
  }
  return false;
}

template <class T>
struct Accepted;  // check(const T&): the accepted-message contract for T

template <class T>
int fuzz_inbound(const std::uint8_t* data, std::size_t size) {
  if (size > 1 << 20) {
    return 0;  // LCM's UDP transport cannot deliver more (and decode takes an int length)
  }
  T m{};
  const int n = m.decode(data, 0, static_cast<int>(size));
  if (n < 0) {
    return 0;
  }
  ADPILOT_FUZZ_REQUIRE(n == m.getEncodedSize());
  ADPILOT_FUZZ_REQUIRE(static_cast<std::size_t>(n) <= size);
  std::vector<std::uint8_t> again(static_cast<std::size_t>(n));
  ADPILOT_FUZZ_REQUIRE(m.encode(again.data(), 0, n) == n);
  ADPILOT_FUZZ_REQUIRE(std::memcmp(again.data(), data, again.size()) == 0);

  const telemetry::Reject r = telemetry::validate(m, fuzz_limits(), kNowUs);
  ADPILOT_FUZZ_REQUIRE(static_cast<std::size_t>(r) < telemetry::kRejectCount);
  ADPILOT_FUZZ_REQUIRE(r != telemetry::Reject::kUndecodable && r != telemetry::Reject::kQueueFull);
  if (r == telemetry::Reject::kNone) {
    Accepted<T>::check(m);
  }
  return 0;
}

template <>
struct Accepted<adpilot::operator_command_t> {
  static void check(const adpilot::operator_command_t& m) {
    using C = adpilot::operator_command_t;
    const telemetry::InboundLimits& l = fuzz_limits();
    ADPILOT_FUZZ_REQUIRE(m.target_vehicle_id == l.own_vehicle_id);
    ADPILOT_FUZZ_REQUIRE(m.command == C::COMMAND_ENGAGE || m.command == C::COMMAND_DISENGAGE ||
                         m.command == C::COMMAND_LANE_CHANGE_LEFT ||
                         m.command == C::COMMAND_LANE_CHANGE_RIGHT ||
                         m.command == C::COMMAND_STOP || m.command == C::COMMAND_SET_MODE ||
                         m.command == C::COMMAND_HEARTBEAT);
    if (m.command == C::COMMAND_SET_MODE) {
      ADPILOT_FUZZ_REQUIRE(m.mode == C::MODE_LANE_KEEP || m.mode == C::MODE_LANE_CHANGE ||
                           m.mode == C::MODE_FOLLOW || m.mode == C::MODE_LEARN);
    }
    // STOP and DISENGAGE are honoured whatever their utime (they only make the car safer).
    if (m.command != C::COMMAND_STOP && m.command != C::COMMAND_DISENGAGE) {
      ADPILOT_FUZZ_REQUIRE(fresh(m.utime, l.max_age_us_command));
    }
  }
};

template <>
struct Accepted<adpilot::neighbours_t> {
  static void check(const adpilot::neighbours_t& m) {
    const telemetry::InboundLimits& l = fuzz_limits();
    ADPILOT_FUZZ_REQUIRE(m.source == adpilot::neighbours_t::SOURCE_V2V ||
                         m.source == adpilot::neighbours_t::SOURCE_ROADSIDE);
    ADPILOT_FUZZ_REQUIRE(known(
        m.source == adpilot::neighbours_t::SOURCE_V2V ? l.known_vehicle_ids : l.known_roadside_ids,
        m.sender_id));
    ADPILOT_FUZZ_REQUIRE(m.count >= 0 && m.count <= 8);
    ADPILOT_FUZZ_REQUIRE(fresh(m.utime, l.max_age_us_neighbours));
    for (int i = 0; i < m.count; ++i) {
      const adpilot::neighbour_t& v = m.vehicles[i];
      ADPILOT_FUZZ_REQUIRE(std::isfinite(v.position_m) && std::isfinite(v.speed_mps));
      ADPILOT_FUZZ_REQUIRE(std::fabs(v.position_m) <= l.max_abs_position_m);
      ADPILOT_FUZZ_REQUIRE(std::fabs(v.speed_mps) <= l.max_abs_speed_mps);
      ADPILOT_FUZZ_REQUIRE(v.lane >= 0 && v.lane < l.lane_count);
      ADPILOT_FUZZ_REQUIRE(known(l.known_vehicle_ids, v.vehicle_id));
      ADPILOT_FUZZ_REQUIRE(fresh(v.utime, l.max_age_us_neighbours));
    }
  }
};

template <>
struct Accepted<adpilot::leader_t> {
  static void check(const adpilot::leader_t& m) {
    const telemetry::InboundLimits& l = fuzz_limits();
    for (const double v : {m.x_m, m.y_m, m.yaw_rad, m.position_m, m.speed_mps, m.accel_mps2,
                           m.yaw_rate_radps, m.curvature_1pm}) {
      ADPILOT_FUZZ_REQUIRE(std::isfinite(v));
    }
    ADPILOT_FUZZ_REQUIRE(known(l.known_vehicle_ids, m.vehicle_id));
    ADPILOT_FUZZ_REQUIRE(m.lane >= 0 && m.lane < l.lane_count);
    for (const double v : {m.x_m, m.y_m, m.position_m}) {
      ADPILOT_FUZZ_REQUIRE(std::fabs(v) <= l.max_abs_position_m);
    }
    ADPILOT_FUZZ_REQUIRE(std::fabs(m.speed_mps) <= l.max_abs_speed_mps);
    ADPILOT_FUZZ_REQUIRE(std::fabs(m.accel_mps2) <= l.max_abs_accel_mps2);
    // Physical bounds of a car (validate.cpp): heading within two turns either way, yaw rate
    // 10 rad/s, path radius at least 0.01 m.
    ADPILOT_FUZZ_REQUIRE(std::fabs(m.yaw_rad) <= 4.0 * adpilot::math::kPi);
    ADPILOT_FUZZ_REQUIRE(std::fabs(m.yaw_rate_radps) <= 10.0);
    ADPILOT_FUZZ_REQUIRE(std::fabs(m.curvature_1pm) <= 100.0);
    ADPILOT_FUZZ_REQUIRE(fresh(m.utime, l.max_age_us_leader));
  }
};

template <>
struct Accepted<adpilot::depth_t> {
  static void check(const adpilot::depth_t& m) {
    const telemetry::InboundLimits& l = fuzz_limits();
    for (const float v : {m.centre_m, m.left_m, m.right_m, m.max_range_m}) {
      ADPILOT_FUZZ_REQUIRE(std::isfinite(v));
    }
    ADPILOT_FUZZ_REQUIRE(m.max_range_m > 0.0f && m.max_range_m <= l.max_depth_range_m);
    for (const float d : {m.centre_m, m.left_m, m.right_m}) {
      ADPILOT_FUZZ_REQUIRE(d >= 0.0f && d <= m.max_range_m);
    }
    ADPILOT_FUZZ_REQUIRE(fresh(m.utime, l.max_age_us_depth));
  }
};

}  // namespace adpilot::fuzz

// One libFuzzer target per message type: a .cpp that includes this header with
// ADPILOT_FUZZ_MESSAGE set to the type.
#ifdef ADPILOT_FUZZ_MESSAGE
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return adpilot::fuzz::fuzz_inbound<ADPILOT_FUZZ_MESSAGE>(data, size);
}
#endif
