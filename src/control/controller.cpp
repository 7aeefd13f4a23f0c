// The daemon's functional core: estimate → decide → control and learn → actuate, per tick. The
// learning half (data storing, raw window, output history, gains per bin) is
// controller_learning.cpp.
#include "adpilot/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "adpilot/math/constants.hpp"
#include "adpilot/model/lateral.hpp"

using adpilot::math::kDegToRad;
using adpilot::math::kRadToDeg;

namespace adpilot::control {

namespace {

bool finite(const Eigen::Vector4d& v) noexcept {
  return std::isfinite(v(0)) && std::isfinite(v(1)) && std::isfinite(v(2)) && std::isfinite(v(3));
}

}  // namespace

Controller::Controller(const Config& config, GainSchedule gains)
    : config_(config),
      gains_(std::move(gains)),
      filter_(config.estimator),
      plausibility_(config.safety.plausibility),
      manoeuvre_(config.safety.manoeuvre, config.lane.start_lane),
      actuator_(config.actuation),
      exploration_(config.control.exploration, config.control.sample_time_s, 1),
      window_(WindowRecorder::for_window(config.control.learning_samples,
                                         config.control.sample_time_s)),
      engagement_(config.safety.engage_on_start),
      depth_(config.depth) {
  bin_count_ = static_cast<int>(gains_.bin_count());
  if (bin_count_ < 1 || bin_count_ > kMaxBins) {
    throw std::invalid_argument("control.speed_bin_edges_mps: 1.." + std::to_string(kMaxBins) +
                                " bins allowed");
  }
  output_mode_ = config.control.feedback == ControlConfig::Feedback::kOutput;
  gain_size_ = output_mode_ ? OutputFeedbackConfig::kGainSize : 4;
  if (static_cast<int>(gains_.gain_size()) != gain_size_) {
    throw std::invalid_argument("gain store: the lateral gain has " + std::to_string(gain_size_) +
                                " entries in this feedback mode, the store has " +
                                std::to_string(gains_.gain_size()));
  }
  bins_.reserve(static_cast<std::size_t>(bin_count_));
  for (int b = 0; b < bin_count_; ++b) {
    bins_.emplace_back(config, b, gains_.is_learned(static_cast<std::size_t>(b)));
  }
  for (const ScheduledRequest& s : config.schedule) {
    schedule_.push_back({s, false});
  }
  if (config.platoon.enabled) {
    model::LateralParams car = config.vehicle;
    platoon_ = std::make_unique<follow::PlatoonFollower>(config.platoon, car,
                                                         config.control.sample_time_s);
  }
  out_.k = Gain::Zero(1, gain_size_);
  out_.output_feedback = output_mode_;
}

estimation::SampleResult Controller::add_fix(const estimation::PositionFix& fix) noexcept {
  if (fix.valid &&
      plausibility_.check(fix.utime_us, fix.x_m, fix.y_m) != safety::FixVerdict::kPlausible) {
    return estimation::SampleResult::kImplausible;  // never reaches the filter
  }
  const estimation::SampleResult r = filter_.add_fix(fix);
  if (window_.active() && fix.valid &&
      (r == estimation::SampleResult::kAccepted || r == estimation::SampleResult::kReplayed)) {
    // x1 about the window's lane centre, as estimation::lateral_state forms it.
    window_.add_offset(fix.utime_us, lateral_sign() * (fix.y_m - window_.lane_centre_y_m()));
  }
  return r;
}

estimation::SampleResult Controller::add_imu(const estimation::ImuSample& imu) noexcept {
  const estimation::SampleResult r = filter_.add_imu(imu);
  if (window_.active() && imu.yaw_rate_valid &&
      (r == estimation::SampleResult::kAccepted || r == estimation::SampleResult::kReplayed)) {
    window_.add_yaw_rate(imu.utime_us, config_.estimator.gyro_z_sign * imu.yaw_rate_radps);  // x4
  }
  return r;
}

void Controller::set_applied_steering(double steering_rad) noexcept {
  applied_rad_ = steering_rad;
  applied_reported_ = true;
  if (pending_.valid) {
    pending_.u_rad = steering_rad;
  }
  if (history_pushed_) {
    history_.u_rad[0] = steering_rad;
  }
  if (window_u_pushed_) {
    window_.set_last_steering(steering_rad);
  }
}

bool Controller::speed_steady(std::int64_t now_us, double v_target) const noexcept {
  return speed_settled_since_us_ >= 0 &&
         now_us - speed_settled_since_us_ >= static_cast<std::int64_t>(kSpeedSettleS * 1e6) &&
         std::abs(settled_speed_mps_ - v_target) < 1e-9;
}

double Controller::actuator_steering_rad() const noexcept {
  return actuation::steering_deg_from_servo_deg(out_.actuator.steering_servo_deg) * kDegToRad;
}

double Controller::lateral_sign() const noexcept {
  return config_.lane.convention == estimation::LateralConvention::kReportEq3 ? -1.0 : 1.0;
}

const actuation::ActuatorOutput& Controller::hold_neutral(double dt_s) noexcept {
  out_.actuator = actuator_.hold_neutral(dt_s);
  settled_speed_mps_ = 0.0;
  speed_settled_since_us_ = -1;
  out_.command = actuation::DriveCommand{};
  pending_.valid = false;
  return out_.actuator;
}

double Controller::lane_centre_y(int lane) const noexcept {
  // Lanes count leftwards from lane 0. +Y is left of travel in the model-consistent reading of
  // eq. (3) and right of travel in the report's (see estimation::LateralConvention).
  const double side =
      config_.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  return config_.lane.lane0_centre_y_m + side * lane * config_.lane.width_m;
}

bool Controller::off_road(double y_m) const noexcept {
  // The road spans lane 0's outer edge to lane count−1's: centres ± width/2.
  const double a = lane_centre_y(0);
  const double b = lane_centre_y(config_.lane.count - 1);
  const double margin = 0.5 * config_.lane.width_m + config_.safety.plausibility.off_road_m;
  return !(y_m >= std::min(a, b) - margin && y_m <= std::max(a, b) + margin);
}

int Controller::lane_of(double y_m) const noexcept {
  const double side =
      config_.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  const double f = side * (y_m - config_.lane.lane0_centre_y_m) / config_.lane.width_m;
  if (!std::isfinite(f)) {
    return -1;
  }
  const long lane = std::lround(f);
  return static_cast<int>(std::clamp<long>(lane, 0, config_.lane.count - 1));
}

void Controller::settle(std::int64_t now_us) noexcept {
  if (!settled_) {
    settled_ = true;
    settled_us_ = now_us;
  }
}

safety::Request Controller::scheduled_request(std::int64_t now_us) noexcept {
  for (Scheduled& s : schedule_) {
    if (s.fired) {
      continue;
    }
    std::int64_t origin = start_us_;
    if (s.entry.after_learning) {
      if (!settled_) {
        continue;
      }
      origin = settled_us_;
    }
    if (now_us - origin >= static_cast<std::int64_t>(std::llround(s.entry.time_s * 1e6))) {
      s.fired = true;
      return s.entry.request;
    }
  }
  return safety::Request::kNone;
}

const ControllerOutput& Controller::tick(const ControllerInput& in) noexcept {
  TickState t;
  t.previous_manoeuvre = manoeuvre_.output();
  begin_tick(in);
  window_learning(in);
  estimate(in, t);
  decide(in, t);
  observe(in, t);
  platoon_step(in, t);
  control_law(in, t);
  store_sample(in, t);
  return actuate(in, t);
}

void Controller::begin_tick(const ControllerInput& in) noexcept {
  if (!applied_reported_) {  // no shell (tests): the actuator's last steering
    applied_rad_ = actuator_steering_rad();
  }
  applied_reported_ = false;
  out_.now_us = in.now_us;
  out_.learning_event = false;
  out_.gain_accepted = false;
  out_.trial_started = false;
  out_.trial_ended = false;
  out_.learned_bin = -1;
  out_.window_ready = false;
  window_u_pushed_ = false;
  if (start_us_ < 0) {
    start_us_ = in.now_us;
    start_epoch_us_ = in.now_epoch_us;
    const int start_bin = static_cast<int>(gains_.bin_of(config_.control.cruise_speed_mps));
    if (!bins_[static_cast<std::size_t>(start_bin)].collecting()) {
      settle(in.now_us);
    }
  }
  ++ticks_;
}

// The pose and the faults it implies: stale or implausible position, a filter reset, the
// operator's heartbeat.
void Controller::estimate(const ControllerInput& in, TickState& t) noexcept {
  out_.pose = filter_.estimate(in.now_us);
  const estimation::PoseEstimate& pose = out_.pose;
  t.pose_ok = pose.initialised && !pose.fix_stale &&
              pose.fix_age_us <= config_.safety.position_stale_us && std::isfinite(pose.x_m) &&
              std::isfinite(pose.y_m) && std::isfinite(pose.speed_mps) &&
              std::isfinite(pose.heading_rad);
  t.faults = in.shell_faults;
  if (!t.pose_ok) {
    t.faults |= fault::kPositionStale;
  }
  if (plausibility_.fault(in.now_us) || (t.pose_ok && off_road(pose.y_m))) {
    t.faults |= fault::kImplausiblePosition;
  }
  if (filter_.stats().resets != filter_resets_seen_) {
    // The filter re-initialised at a fix it had refused: wherever the car now is, only the
    // operator may engage again.
    filter_resets_seen_ = filter_.stats().resets;
    engagement_.require_operator();
  }
  if (config_.safety.command_timeout_us > 0 &&
      in.now_epoch_us - std::max(in.last_command_epoch_us, start_epoch_us_) >
          config_.safety.command_timeout_us) {
    t.faults |= fault::kCommandTimeout;  // the ground station's heartbeat stopped
  }
  out_.current_lane = pose.initialised ? lane_of(pose.y_m) : -1;
}

// Engagement, the operator's, the joystick's, the depth rules' and the schedule's requests, and
// one step of the manoeuvre with the gap checker of inequalities (4).
void Controller::decide(const ControllerInput& in, TickState& t) noexcept {
  const estimation::PoseEstimate& pose = out_.pose;
  const int tracked_lane = manoeuvre_.target_lane();
  const estimation::LateralEstimate before =
      estimation::lateral_state(pose, lane_centre_y(tracked_lane), config_.lane.convention);
  safety::ManoeuvreInput mi;
  mi.now_us = in.now_epoch_us;
  mi.ego_position_m = pose.x_m - config_.lane.road_start_x_m + 0.5 * config_.vehicle_length_m;
  mi.ego_speed_mps = pose.speed_mps;
  mi.ego_valid = t.pose_ok;
  mi.lateral.valid = t.pose_ok && finite(before.x);
  mi.lateral.lane = tracked_lane;
  mi.lateral.x1_m = before.x(0);
  mi.lateral.x3_rad = before.x(2);
  if (in.neighbours != nullptr) {
    mi.neighbours = *in.neighbours;
  }
  // Joystick manual override (deadman held) and engagement.
  const JoystickInput* js = in.op.joystick;
  out_.manual = js != nullptr && js->connected && js->manual_active;
  const safety::Request joystick_request = engagement_.update(in.op, t.faults, in.now_us);
  safety::Request request = in.op.request;
  if (request == safety::Request::kNone) {
    request = joystick_request;
  }
  request = depth_rules(in, request);
  if (in.op.engage) {
    depth_.acknowledge();  // the operator has looked at it
  }
  out_.emergency_stop = depth_.emergency_stop();
  const bool engaged = engagement_.engaged();
  out_.engaged = engaged;
  out_.engage_refused_faults = engagement_.refused_faults();
  if (request == safety::Request::kNone && engaged && !out_.manual) {
    request = scheduled_request(in.now_us);  // a schedule entry fires only while engaged
  }
  mi.request = engaged && !out_.manual ? request : safety::Request::kNone;
  out_.request = mi.request;
  out_.manoeuvre = manoeuvre_.step(mi);
  const safety::ManoeuvreOutput& man = out_.manoeuvre;
  if (out_.depth_request && man.request_outcome != safety::RequestOutcome::kAccepted &&
      man.request_outcome != safety::RequestOutcome::kWaiting) {
    depth_.refused();  // refused (e.g. a gap): ask again on a later reading
  }
  out_.lane_centre_y_m = lane_centre_y(man.target_lane);
  t.lateral = estimation::lateral_state(pose, out_.lane_centre_y_m, config_.lane.convention);
  out_.x = t.lateral.x;
  out_.lateral_valid = t.pose_ok && finite(t.lateral.x);
  t.v_target =
      man.driving_type == 2 ? config_.control.follow_speed_mps : config_.control.cruise_speed_mps;
  out_.speed_bin = static_cast<int>(gains_.bin_of(t.v_target));
  out_.speed_bin_mps = t.v_target;
}

// Item 5 of the learning issue: once the speed bin's gain came from an identified model, x2 and
// x4 are that model's observer's (side slip included), not lateral_state()'s v·sin ψ. Only at
// a steady commanded speed near the one the model was identified at (its A depends on 1/v,
// eq. (1); the estimated speed is too noisy from ±2 cm fixes to decide), about the map origin so
// that a change of target lane does not step it; anything else resets it to the kinematic x.
void Controller::observe(const ControllerInput& in, TickState& t) noexcept {
  out_.x_kinematic = t.lateral.x;
  out_.observer_active = false;
  const int bin = out_.speed_bin;
  const BinModel& m = models_[static_cast<std::size_t>(bin)];
  const bool usable = m.valid && !output_mode_ && out_.lateral_valid &&
                      config_.lane.convention == estimation::LateralConvention::kModelYLeft &&
                      speed_steady(in.now_us, t.v_target) &&
                      std::abs(t.v_target - m.speed_mps) <= kObserverSpeedBand * m.speed_mps;
  if (!usable) {
    observer_.reset();
    return;
  }
  Eigen::Vector4d z = t.lateral.x;
  const double origin = lateral_sign() * out_.lane_centre_y_m;
  z(0) += origin;
  if (!observer_.initialised() || observer_bin_ != bin) {
    observer_.initialise(z, t.lateral.covariance, applied_rad_);  // the road wheel near u
    observer_bin_ = bin;
  } else {
    if (m.servo) {
      observer_.predict(m.f, m.g, applied_rad_);
    } else {
      observer_.predict(m.a, m.b, applied_rad_);
    }
    if (!observer_.update(z, t.lateral.covariance)) {
      observer_.reset();
      return;
    }
  }
  t.lateral.x(1) = observer_.x()(1);
  t.lateral.x(3) = observer_.x()(3);
  out_.x = t.lateral.x;
  out_.observer_active = true;
}

// The depth camera's rules (Figs. 16-17, control/depth_rules.hpp); their emergency stop needs
// the operator's ENGAGE.
safety::Request Controller::depth_rules(const ControllerInput& in,
                                        safety::Request request) noexcept {
  DepthRules::Context c;
  c.now_epoch_us = in.now_epoch_us;
  c.active = engagement_.engaged() && !out_.manual;
  c.phase = manoeuvre_.phase();
  c.target_lane = manoeuvre_.target_lane();
  c.current_lane = out_.current_lane;
  const DepthRules::Result r = depth_.step(in.depth, c, request);
  out_.depth_request = r.change_requested;
  if (r.emergency_stop) {
    engagement_.require_operator();
  }
  return r.request;
}

// The platoon follower: after a completed change, behind the V2V leader in the new lane.
void Controller::platoon_step(const ControllerInput& in, const TickState& t) noexcept {
  const safety::ManoeuvreOutput& man = out_.manoeuvre;
  const bool was_platooning = out_.platooning;
  out_.platooning = false;
  if (!platoon_) {
    out_.platoon_reason = "platoon mode off";
  } else if (man.phase != safety::Phase::kFollowLane) {
    out_.platoon_reason = "lane change not completed";
  } else if (!engagement_.engaged() || out_.manual || t.faults != 0) {
    out_.platoon_reason = "not engaged, manual or faulted";
  } else if (!in.leader_valid) {
    out_.platoon_reason = "no leader message yet";
  } else if (in.leader_lane != man.target_lane) {
    out_.platoon_reason = "the leader is not in the target lane";
  } else {
    if (!was_platooning) {
      platoon_->reset(out_.actuator.speed_mps);  // bumpless: from the speed driven now
    }
    const estimation::PoseEstimate& pose = out_.pose;
    follow::VehicleState self;
    self.x_m = pose.x_m;
    self.y_m = pose.y_m;
    self.yaw_rad = pose.heading_rad;
    self.speed_mps = pose.speed_mps;
    self.yaw_rate_radps = pose.yaw_rate_radps;
    self.slip_rad = 0.0;  // not observable from the kinematic filter
    out_.platoon = platoon_->step(in.leader, self, in.dt_s, in.now_epoch_us - in.leader_utime_us);
    out_.platooning = true;
    out_.platoon_reason = "";
  }
}

// u = −K(speed)·x (or u = −K̃·z, eq. (25)) plus the exploration while the bin collects.
void Controller::control_law(const ControllerInput& in, TickState& t) noexcept {
  const auto bin = static_cast<std::size_t>(out_.speed_bin);
  trial_step(in, t);
  out_.k = gain_for_bin(out_.speed_bin, &out_.k_learned);
  if (out_.on_trial) {
    out_.k = bins_[bin].trial_gain();
    out_.k_learned = true;
  }
  if (output_mode_) {
    // u_k = −K̃·z_k from the history of ticks k−1, k−2 (eq. (25)); no velocity estimate.
    out_.history_ready = history_.count >= OutputFeedbackConfig::kObservations;
    out_.z = history_about(out_.lane_centre_y_m);
    out_.u_feedback_rad = out_.history_ready ? -(out_.k * out_.z)(0, 0) : 0.0;
  } else {
    out_.history_ready = true;
    out_.u_feedback_rad = -(out_.k * t.lateral.x)(0, 0);
  }
  t.collecting = bins_[bin].collecting() && t.autonomous_lane_keeping &&
                 speed_steady(in.now_us, t.v_target) && out_.history_ready;
  out_.exploration_rad =
      t.collecting ? exploration_.value(0, bins_[bin].next_exploration_step()) : 0.0;
  double u = out_.u_feedback_rad + out_.exploration_rad;
  if (out_.lateral_valid && !std::isfinite(u)) {
    t.faults |= fault::kNonFinite;
  }
  const double u_max = config_.control.max_steering_rad;
  t.u_rad = std::clamp(u, -u_max, u_max);
  out_.u_request_rad = t.u_rad;
}

// Faults first (neutral), then manual, disengaged (neutral) or the driving type's command.
// Manual driving (the deadman held) goes on through the two faults that concern autonomy only:
// no position fix (driving by hand needs none) and a silent ground station (the heartbeat guards
// the link that engages and steers autonomy; the operator holding the joystick needs none).
const ControllerOutput& Controller::actuate(const ControllerInput& in,
                                            const TickState& t) noexcept {
  const safety::ManoeuvreOutput& man = out_.manoeuvre;
  const std::uint32_t faults = t.faults;
  const Eigen::Vector4d& x = t.lateral.x;
  // Output feedback's y about the map origin (x1 about the target centre plus sign·centre).
  const double x1_origin = x(0) + lateral_sign() * out_.lane_centre_y_m;
  const bool y_valid = out_.lateral_valid;
  out_.new_faults = faults & ~previous_faults_;
  previous_faults_ = faults;
  out_.active_faults = faults;
  constexpr std::uint32_t kAutonomyOnly = fault::kPositionStale | fault::kCommandTimeout;
  if ((faults & ~kAutonomyOnly) != 0 || (faults != 0 && !out_.manual)) {
    if (out_.new_faults != 0 && man.phase != safety::Phase::kKeepLane) {
      manoeuvre_.reset(out_.current_lane >= 0 ? out_.current_lane : manoeuvre_.origin_lane());
    }
    hold_neutral(in.dt_s);
    record_history(y_valid, x1_origin, x(2));
    return out_;
  }
  actuation::DriveCommand cmd;
  if (out_.manual) {
    const JoystickInput* js = in.op.joystick;
    cmd.type = actuation::DrivingType::kLaneChanging;
    cmd.steering_servo_deg =
        actuation::servo_deg_from_steering_deg(-js->steering * actuation::kSteeringLimitDeg);
    cmd.speed_mps = js->throttle * actuation::spec(cmd.type).speed_max_mps;
    pending_.valid = false;
  } else if (!engagement_.engaged()) {
    hold_neutral(in.dt_s);
    record_history(y_valid, x1_origin, x(2));
    return out_;
  } else {
    cmd.type = man.driving_type == 2 ? actuation::DrivingType::kLaneFollowing
                                     : actuation::DrivingType::kLaneChanging;
    cmd.steering_servo_deg = actuation::servo_deg_from_steering_deg(t.u_rad * kRadToDeg);
    cmd.speed_mps = t.v_target;
    if (out_.platooning) {
      // The follower's speed command always (it brakes on its own faults); its steering only
      // when it is healthy, else the lane controller keeps the lane.
      const double u_max = config_.control.max_steering_rad;
      cmd.type = actuation::DrivingType::kPlatooning;
      cmd.speed_mps = out_.platoon.speed_command_mps;
      if (out_.platoon.ok) {
        const double steer = std::clamp(out_.platoon.steering_rad, -u_max, u_max);
        out_.u_request_rad = steer;
        cmd.steering_servo_deg = actuation::servo_deg_from_steering_deg(steer * kRadToDeg);
      }
    }
  }
  out_.command = cmd;
  out_.actuator = actuator_.update(cmd, in.dt_s);
  if (out_.actuator.speed_mps != settled_speed_mps_ || out_.actuator.neutral) {
    settled_speed_mps_ = out_.actuator.speed_mps;
    speed_settled_since_us_ = out_.actuator.neutral ? -1 : in.now_us;
  }
  // Until the shell reports the quantised value, the applied steering is the actuator's.
  if (pending_.valid) {
    pending_.u_rad = actuator_steering_rad();
  }
  record_history(y_valid, x1_origin, x(2));
  return out_;
}

}  // namespace adpilot::control
