// Synthetic telemetry frames (see demo.hpp).
#include "adpilot/telemetry/demo.hpp"

#include <algorithm>
#include <cmath>

#include "adpilot/math/constants.hpp"

using adpilot::math::kPi;

namespace adpilot::telemetry {

namespace {
constexpr double kLaneWidthM = 0.6;      // scaled-car lanes
constexpr double kChangePeriodS = 10.0;  // one lane change every period
constexpr double kSpeedMps = 1.2;
}  // namespace

namespace {

// Where the demo car is: a well-damped response from one lane width away after each change
// (eqs. (1)-(2) closed loop), a change every kChangePeriodS through lanes 1, 2, 1, 0.
struct DemoLateral {
  int target_lane = 0, previous_lane = 0;
  double since = 0.0;  // time since the last lane change began
  double e1 = 0.0, e1_dot = 0.0, e2 = 0.0, e2_dot = 0.0;
  double lane_y = 0.0;
};

DemoLateral demo_lateral(double t_s) {
  DemoLateral l;
  const int change = static_cast<int>(t_s / kChangePeriodS);
  const double since = t_s - change * kChangePeriodS;
  l.since = since;
  constexpr int kLanes[4] = {1, 2, 1, 0};  // target lane of change 0, 1, 2, ... (cyclic)
  l.target_lane = kLanes[change % 4];
  l.previous_lane = change == 0 ? 0 : kLanes[(change - 1) % 4];
  // Lateral error: a well-damped response from one lane width away (eqs. (1)-(2) closed loop).
  const double e0 = (l.previous_lane - l.target_lane) * kLaneWidthM;
  const double wn = 1.6;
  const double zeta = 0.8;
  const double wd = wn * std::sqrt(1.0 - zeta * zeta);
  const double decay = std::exp(-zeta * wn * since);
  l.e1 = e0 * decay * (std::cos(wd * since) + zeta * wn / wd * std::sin(wd * since));
  l.e1_dot = -e0 * decay * (wn * wn / wd) * std::sin(wd * since);
  l.e2 = std::atan2(l.e1_dot, kSpeedMps);
  l.e2_dot = 0.2 * std::cos(wd * since) * decay;
  l.lane_y = l.target_lane * kLaneWidthM;
  return l;
}

void fill_demo_state(double t_s, std::int64_t utime_us, std::int64_t tick, const DemoLateral& l,
                     adpilot::vehicle_state_t& s) {
  using V = adpilot::vehicle_state_t;
  const double e1 = l.e1, e1_dot = l.e1_dot, e2 = l.e2, e2_dot = l.e2_dot;
  const double lane_y = l.lane_y;
  const int target_lane = l.target_lane, previous_lane = l.previous_lane;
  s.utime = utime_us;
  s.tick = tick;
  s.x_m = kSpeedMps * t_s;
  s.y_m = lane_y + e1;
  s.yaw_rad = e2;
  s.speed_mps = kSpeedMps + 0.05 * std::sin(0.7 * t_s);
  s.yaw_rate_rad_s = e2_dot;
  s.lateral_error[0] = e1;
  s.lateral_error[1] = e1_dot;
  s.lateral_error[2] = e2;
  s.lateral_error[3] = e2_dot;
  s.lane_centre_y_m = lane_y;
  s.current_lane =
      static_cast<std::int8_t>(std::fabs(e1) > kLaneWidthM / 2 ? previous_lane : target_lane);
  s.target_lane = static_cast<std::int8_t>(target_lane);
  s.driving_type = 1;
  s.manoeuvre = std::fabs(e1) > 0.05 ? V::MANOEUVRE_CHANGE : V::MANOEUVRE_KEEP;
}

constexpr double kDemoGain[4] = {1.05, 0.42, 2.1, 0.18};

void fill_demo_actuator(std::int64_t utime_us, std::int64_t tick, const DemoLateral& l,
                        adpilot::actuator_command_t& a) {
  const double e1 = l.e1, e1_dot = l.e1_dot, e2 = l.e2, e2_dot = l.e2_dot;
  const double* k_gain = kDemoGain;
  const double steer_rad =
      -(k_gain[0] * e1 + k_gain[1] * e1_dot + k_gain[2] * e2 + k_gain[3] * e2_dot);
  const double steer_deg = steer_rad * 180.0 / kPi;
  a.utime = utime_us;
  a.tick = tick;
  a.driving_type = 1;
  a.steering_request_deg = steer_deg;
  a.steering_deg = std::clamp(steer_deg, -25.0, 25.0);
  a.speed_request_mps = kSpeedMps;
  a.speed_mps = kSpeedMps;
  a.steering_pulse_us = static_cast<float>(1500.0 + a.steering_deg * 20.0);
  a.throttle_pulse_us = static_cast<float>(1500.0 + 60.0 * a.speed_mps);
  a.steering_limited = a.steering_deg != a.steering_request_deg;
  a.speed_limited = false;
  a.outputs_enabled = true;
}

void fill_demo_adp(std::int64_t utime_us, double since, adpilot::adp_status_t& d) {
  const double* k_gain = kDemoGain;
  // Learner: explores for 2 s of every period, then iterates with ‖ΔP‖ shrinking geometrically.
  d.utime = utime_us;
  const int iteration = since < 2.0 ? 0 : std::min(12, static_cast<int>((since - 2.0) * 4.0) + 1);
  d.phase = since < 2.0 ? adpilot::adp_status_t::PHASE_EXPLORING
                        : (iteration < 12 ? adpilot::adp_status_t::PHASE_LEARNING
                                          : adpilot::adp_status_t::PHASE_APPLIED);
  d.samples = static_cast<std::int32_t>(std::min(since, 2.0) * 50.0);
  d.rejected_samples = 0;
  d.rank = std::min(15, d.samples / 6);
  d.rank_required = 15;  // n(n+1)/2 + nm + m(m+1)/2 for n = 4, m = 1
  d.condition = 1.0e4 / (1.0 + d.samples);
  d.iteration = iteration;
  d.delta_p = iteration == 0 ? 0.0 : 10.0 * std::pow(0.1, iteration);
  d.feedback = adpilot::adp_status_t::FEEDBACK_STATE;
  d.gain_size = 4;
  for (int i = 0; i < 4; ++i) {
    d.k[i] = k_gain[i] * (1.0 + 0.3 * std::pow(0.5, iteration));
    for (int j = 0; j < 4; ++j) {
      d.p[i][j] = (i == j ? 2.0 + i : 0.1 / (1 + i + j)) * (1.0 + 0.1 * std::pow(0.5, iteration));
    }
  }
  d.converged = iteration >= 12;
  d.speed_bin = 2;
  d.speed_bin_mps = 1.2;
  d.result = iteration == 0 ? adpilot::adp_status_t::RESULT_NONE : adpilot::adp_status_t::RESULT_OK;
}

void fill_demo_gap(double t_s, std::int64_t utime_us, const adpilot::vehicle_state_t& s,
                   adpilot::gap_status_t& g) {
  using V = adpilot::vehicle_state_t;
  using G = adpilot::gap_status_t;
  // Gaps: four neighbours drifting; S_i = h v_i + L.
  g.utime = utime_us;
  g.ego_position_m = s.x_m;
  g.ego_speed_mps = s.speed_mps;
  g.headway_s = 0.65;
  g.standstill_m = 0.25;
  const double offsets[4] = {3.0, -2.5, 2.0, -3.0};  // LT, FT, LC, FC relative positions, m
  bool safe = true;
  for (int i = 0; i < 4; ++i) {
    const double wobble = 0.8 * std::sin(0.3 * t_s + i);
    g.present[i] = true;
    g.vehicle_id[i] = 2 + i;
    g.position_m[i] = s.x_m + offsets[i] + wobble;
    g.speed_mps[i] = kSpeedMps + 0.1 * std::cos(0.3 * t_s + i);
    g.safe_distance_m[i] = g.headway_s * g.speed_mps[i] + g.standstill_m;
    g.margin_m[i] = std::fabs(g.position_m[i] - s.x_m) - g.safe_distance_m[i];
    safe = safe && g.margin_m[i] >= 0.0;
  }
  g.current_lane = s.current_lane;
  g.target_lane = s.target_lane;
  const bool changing = s.manoeuvre == V::MANOEUVRE_CHANGE;
  g.decision = !changing ? G::DECISION_KEEP : (safe ? G::DECISION_CHANGE : G::DECISION_ABORT);
  g.abort_reason = G::ABORT_NONE;
  if (g.decision == G::DECISION_ABORT) {
    for (int i = 0; i < 4; ++i) {
      if (g.margin_m[i] < 0.0) {
        g.abort_reason = static_cast<std::int8_t>(G::ABORT_LT_GAP + i);
        break;
      }
    }
  }
}

void fill_demo_health(double t_s, std::int64_t utime_us, std::int64_t tick, adpilot::health_t& h) {
  h.utime = utime_us;
  h.tick = tick;
  h.window_ticks = 50;
  h.period_target_us = 10000.0f;
  h.period_mean_us = 10000.0f + static_cast<float>(3.0 * std::sin(t_s));
  h.period_min_us = 9950.0f;
  h.period_max_us = 10080.0f;
  h.wake_jitter_mean_us = 12.0f;
  h.wake_jitter_max_us = 80.0f;
  h.compute_mean_us = 140.0f;
  h.compute_p99_us = 210.0f;
  h.compute_max_us = 260.0f;
  h.overruns_total = 0;
  h.overrun_streak = 0;
  h.serial_bytes_total = tick * 29;
  h.serial_errors_total = 0;
  h.parser_frames_total = tick / 2;
  h.parser_crc_errors_total = tick / 5000;
  h.parser_resyncs_total = tick / 5000;
  h.i2c_writes_total = tick;
  h.i2c_retries_total = 0;
  h.i2c_errors_total = 0;
  h.telemetry_dropped_total = 0;
  h.inbound_rejected_total = 0;
  h.active_faults = 0;
  h.fault_count_total = 0;
}

}  // namespace

void fill_demo_frame(double t_s, std::int64_t utime_us, std::int64_t tick, DemoFrame* f) noexcept {
  const DemoLateral l = demo_lateral(t_s);
  fill_demo_state(t_s, utime_us, tick, l, f->state);
  fill_demo_actuator(utime_us, tick, l, f->actuator);
  fill_demo_adp(utime_us, l.since, f->adp);
  fill_demo_gap(t_s, utime_us, f->state, f->gap);
  fill_demo_health(t_s, utime_us, tick, f->health);
}

}  // namespace adpilot::telemetry
