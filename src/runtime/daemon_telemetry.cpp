// The daemon's telemetry (daemon.hpp): the fixed-size LCM structs filled in place every tick.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "adpilot/math/constants.hpp"
#include "adpilot/runtime/daemon.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::runtime {

namespace {

std::int8_t manoeuvre_code(safety::Phase phase, bool engaged) noexcept {
  using V = adpilot::vehicle_state_t;
  if (!engaged) {
    return V::MANOEUVRE_STOP;
  }
  switch (phase) {
    case safety::Phase::kKeepLane:
    case safety::Phase::kWaitForGap:
      return V::MANOEUVRE_KEEP;
    case safety::Phase::kChangeLane:
      return V::MANOEUVRE_CHANGE;
    case safety::Phase::kAbort:
      return V::MANOEUVRE_ABORT;
    case safety::Phase::kFollowLane:
      return V::MANOEUVRE_FOLLOW;
  }
  return V::MANOEUVRE_STOP;
}

std::int8_t result_code(const control::BinStatus& st) noexcept {
  using A = adpilot::adp_status_t;
  if (!st.has_result) {
    return A::RESULT_NONE;
  }
  if (st.trial_breached) {
    return A::RESULT_TRIAL_BREACH;
  }
  switch (st.last_status) {
    case adp::LearnStatus::kOk:
      return A::RESULT_OK;
    case adp::LearnStatus::kInsufficientExcitation:
      return A::RESULT_INSUFFICIENT_EXCITATION;
    case adp::LearnStatus::kNotStabilising:
      return A::RESULT_NOT_STABILISING;
    case adp::LearnStatus::kNumericalFailure:
      return A::RESULT_NUMERICAL_FAILURE;
  }
  return A::RESULT_NONE;
}

}  // namespace

// --- telemetry -------------------------------------------------------------------------------

void Daemon::fill_telemetry(std::int64_t epoch_us, const Tick& tick) noexcept {
  const control::ControllerOutput& o = controller_->output();
  const auto tick_no = static_cast<std::int64_t>(counters_.ticks);
  fill_state(o, epoch_us, tick_no);
  fill_actuator(o, epoch_us, tick_no);
  fill_adp(o, epoch_us);
  fill_gap(o, epoch_us);
  record_period(tick);
  if (telemetry_ != nullptr) {
    telemetry::Publisher& p = telemetry_->publisher();
    p.offer(state_msg_);
    p.offer(actuator_msg_);
    p.offer(adp_msg_);
    p.offer(gap_msg_);
  }
  const auto window_ns = static_cast<std::int64_t>(1e9 / config_.runtime.health_rate_hz);
  if (tick.wake_ns - health_window_start_ns_ >= window_ns) {
    fill_health(o, epoch_us, tick_no, tick);
  }
}

void Daemon::fill_state(const control::ControllerOutput& o, std::int64_t epoch_us,
                        std::int64_t tick_no) noexcept {
  adpilot::vehicle_state_t& s = state_msg_;
  s.utime = epoch_us;
  s.tick = tick_no;
  s.x_m = o.pose.x_m;
  s.y_m = o.pose.y_m;
  s.yaw_rad = o.pose.heading_rad;
  s.speed_mps = o.pose.speed_mps;
  s.yaw_rate_rad_s = o.pose.yaw_rate_radps;
  for (int i = 0; i < 4; ++i) {
    s.lateral_error[i] = o.x(i);
  }
  s.lane_centre_y_m = o.lane_centre_y_m;
  s.current_lane = static_cast<std::int8_t>(o.current_lane);
  s.target_lane = static_cast<std::int8_t>(o.manoeuvre.target_lane);
  s.driving_type =
      static_cast<std::int8_t>(o.actuator.neutral ? 0 : static_cast<int>(o.command.type));
  s.manoeuvre = manoeuvre_code(o.manoeuvre.phase, o.engaged || o.manual);
}

void Daemon::fill_actuator(const control::ControllerOutput& o, std::int64_t epoch_us,
                           std::int64_t tick_no) noexcept {
  adpilot::actuator_command_t& a = actuator_msg_;
  a.utime = epoch_us;
  a.tick = tick_no;
  a.driving_type = state_msg_.driving_type;
  a.steering_request_deg = actuation::steering_deg_from_servo_deg(o.command.steering_servo_deg);
  a.steering_deg = actuation::steering_deg_from_servo_deg(o.actuator.steering_servo_deg);
  a.speed_request_mps = o.command.speed_mps;
  a.speed_mps = o.actuator.speed_mps;
  a.steering_pulse_us = static_cast<float>(o.actuator.steering_pulse_us);
  a.throttle_pulse_us = static_cast<float>(o.actuator.throttle_pulse_us);
  a.steering_limited = o.actuator.steering_limited || o.actuator.rate_limited;
  a.speed_limited = o.actuator.speed_limited;
  a.outputs_enabled = !o.actuator.neutral && output_.ready();
}

void Daemon::fill_adp(const control::ControllerOutput& o, std::int64_t epoch_us) noexcept {
  adpilot::adp_status_t& d = adp_msg_;
  const control::BinStatus& b = controller_->bin_status(o.speed_bin);
  d.utime = epoch_us;
  d.phase = static_cast<std::int8_t>(b.phase);
  d.samples = b.samples;
  d.rejected_samples = b.rejected_samples;
  d.rank = b.rank.rank;
  d.rank_required = controller_->rank_required();
  d.condition = b.rank.condition;
  d.iteration = b.iterations;
  d.delta_p = b.delta_p;
  const int n = controller_->gain_size();
  d.feedback = controller_->output_feedback() ? adpilot::adp_status_t::FEEDBACK_OUTPUT
                                              : adpilot::adp_status_t::FEEDBACK_STATE;
  d.gain_size = static_cast<std::int8_t>(n);
  for (int i = 0; i < control::kMaxGainSize; ++i) {
    d.k[i] = i < n ? o.k(0, i) : 0.0;
    for (int j = 0; j < control::kMaxGainSize; ++j) {
      d.p[i][j] = i < n && j < n ? b.p(i, j) : 0.0;
    }
  }
  d.converged = b.converged;
  d.speed_bin = static_cast<std::int8_t>(o.speed_bin);
  d.speed_bin_mps = o.speed_bin_mps;
  d.result = result_code(b);
}

void Daemon::fill_gap(const control::ControllerOutput& o, std::int64_t epoch_us) noexcept {
  adpilot::gap_status_t& g = gap_msg_;
  const safety::GapStatus& gs = o.manoeuvre.gaps;
  g.utime = epoch_us;
  g.ego_position_m = gs.ego_position_m;
  g.ego_speed_mps = gs.ego_speed_mps;
  g.headway_s = gs.headway_s;
  g.standstill_m = gs.standstill_m;
  for (std::size_t i = 0; i < safety::kSlotCount; ++i) {
    const safety::SlotStatus& slot = gs.slots[i];
    g.present[i] = slot.present();
    g.vehicle_id[i] = slot.present() ? slot.vehicle_id : -1;
    g.position_m[i] = slot.position_m;
    g.speed_mps[i] = slot.speed_mps;
    g.safe_distance_m[i] = slot.safe_distance_m;
    g.margin_m[i] = slot.margin_m;
  }
  g.current_lane = static_cast<std::int8_t>(gs.current_lane);
  g.target_lane = static_cast<std::int8_t>(gs.target_lane);
  g.decision = static_cast<std::int8_t>(o.manoeuvre.phase);
  g.platooning = o.platooning;
  g.leader_id = config_.platoon.leader_id;
  g.leader_distance_m = o.platooning ? o.platoon.distance_m : 0.0;
  g.platoon_spacing_m = o.platooning ? o.platoon.spacing_m : 0.0;
  g.platoon_fault = static_cast<std::int8_t>(o.platooning ? static_cast<int>(o.platoon.fault) : 0);
  g.abort_reason = static_cast<std::int8_t>(o.manoeuvre.abort_reason);
}

// The health window's period statistics.
void Daemon::record_period(const Tick& tick) noexcept {
  if (last_wake_ns_ != 0) {
    const double period_us = static_cast<double>(tick.wake_ns - last_wake_ns_) / 1e3;
    period_sum_us_ += period_us;
    period_min_us_ = period_count_ == 0 ? period_us : std::min(period_min_us_, period_us);
    period_max_us_ = period_count_ == 0 ? period_us : std::max(period_max_us_, period_us);
    ++period_count_;
  }
  last_wake_ns_ = tick.wake_ns;
  ++window_ticks_;
}

// Health at the end of each health window (runtime.health_rate_hz), and the status line.
void Daemon::fill_health(const control::ControllerOutput& o, std::int64_t epoch_us,
                         std::int64_t tick_no, const Tick& tick) noexcept {
  const LoopHealth lh = timer_.health();
  adpilot::health_t& h = health_msg_;
  h.utime = epoch_us;
  h.tick = tick_no;
  h.window_ticks = window_ticks_;
  h.period_target_us = static_cast<float>(timer_.period_ns() / 1e3);
  h.period_mean_us = static_cast<float>(period_count_ > 0 ? period_sum_us_ / period_count_ : 0.0);
  h.period_min_us = static_cast<float>(period_min_us_);
  h.period_max_us = static_cast<float>(period_max_us_);
  h.wake_jitter_mean_us = static_cast<float>(timer_.jitter().mean_ns() / 1e3);
  h.wake_jitter_max_us = static_cast<float>(lh.jitter.max_ns / 1e3);
  h.compute_mean_us = static_cast<float>(timer_.compute().mean_ns() / 1e3);
  h.compute_p99_us = static_cast<float>(lh.compute.p99_ns / 1e3);
  h.compute_max_us = static_cast<float>(lh.compute.max_ns / 1e3);
  h.overruns_total = static_cast<std::int64_t>(lh.overruns);
  h.overrun_streak = static_cast<std::int32_t>(lh.overrun_streak);
  h.serial_bytes_total = static_cast<std::int64_t>(input_.counters().serial_bytes);
  h.serial_errors_total = static_cast<std::int64_t>(input_.counters().serial_errors);
  const drivers::marvelmind::ParserCounters& pc = input_.parser_counters();
  h.parser_frames_total = static_cast<std::int64_t>(pc.frames_ok);
  h.parser_crc_errors_total = static_cast<std::int64_t>(pc.crc_errors);
  h.parser_resyncs_total = static_cast<std::int64_t>(pc.bytes_skipped);
  h.i2c_writes_total = static_cast<std::int64_t>(output_.chip().counters().channel_writes);
  h.i2c_retries_total = static_cast<std::int64_t>(bridge_.i2c_retries());
  h.i2c_errors_total = static_cast<std::int64_t>(output_.chip().counters().failed_writes);
  h.telemetry_dropped_total =
      telemetry_ != nullptr ? static_cast<std::int64_t>(telemetry_->publisher().dropped_total())
                            : 0;
  h.inbound_rejected_total =
      telemetry_ != nullptr ? static_cast<std::int64_t>(telemetry_->inbound().rejected_total()) : 0;
  if (telemetry_ != nullptr) {  // authentication, floods, malformed messages
    const telemetry::Inbound& in = telemetry_->inbound();
    h.inbound_unauthenticated_total = static_cast<std::int64_t>(in.unauthenticated_total());
    h.inbound_trailing_total =
        static_cast<std::int64_t>(in.rejected_total(telemetry::Reject::kTrailing));
    h.inbound_rate_limited_total =
        static_cast<std::int64_t>(in.rejected_total(telemetry::Reject::kRateLimited));
    h.inbound_flood_total = static_cast<std::int64_t>(in.flood_total());
    h.inbound_flags = in.flooding() ? adpilot::health_t::INBOUND_FLOOD : 0;
  }
  h.active_faults = static_cast<std::int32_t>(o.active_faults);
  h.fault_count_total = static_cast<std::int32_t>(counters_.fault_activations);
  if (telemetry_ != nullptr) {
    telemetry_->publisher().offer(h);
  }
  // One line for `systemctl status` (formatted into a fixed buffer: no allocation).
  const bool learned = o.k_learned;
  std::snprintf(status_text_.data(), status_text_.size(),
                "%s, lane %d -> %d, %s, speed bin %d %s, faults 0x%x, overruns %lld",
                o.engaged ? "engaged" : (o.manual ? "manual" : "disengaged (neutral)"),
                o.current_lane, o.manoeuvre.target_lane, safety::to_string(o.manoeuvre.phase),
                o.speed_bin, learned ? "learned K" : "K0/fallback",
                static_cast<unsigned>(o.active_faults), static_cast<long long>(lh.overruns));
  notifier_->status(status_text_.data());
  timer_.reset_statistics();
  health_window_start_ns_ = tick.wake_ns;
  period_sum_us_ = 0.0;
  period_count_ = 0;
  window_ticks_ = 0;
}

}  // namespace adpilot::runtime
