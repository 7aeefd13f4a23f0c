// Actuation: Table 1 limits, steering / ESC calibration maps, slew limits, the ESC reverse rule.
#include "adpilot/actuation/actuator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace adpilot::actuation {
namespace {

constexpr double kMinPulseUs = 800.0;  // beyond any RC servo / ESC range: a calibration typo
constexpr double kMaxPulseUs = 2200.0;
constexpr double kMinNeutralDwellS = 0.06;  // >= 3 frames at 50 Hz (pca9685.md §5.2)

void require(bool ok, const std::string& message) {
  if (!ok) {
    throw std::invalid_argument("actuation config: " + message);
  }
}

void require_pulse(double us, const char* name) {
  require(std::isfinite(us) && us >= kMinPulseUs && us <= kMaxPulseUs,
          std::string(name) + " = " + std::to_string(us) + " µs is outside 800-2200 µs");
}

void require_positive(double v, const char* name) {
  require(std::isfinite(v) && v > 0.0,
          std::string(name) + " must be > 0, got " + std::to_string(v));
}

// Moves `current` towards `target` by at most `max_step`; sets `limited` when it had to stop short.
double slew(double current, double target, double max_step, bool& limited) {
  const double delta = target - current;
  if (std::abs(delta) <= max_step) {
    return target;
  }
  limited = true;
  return current + (delta > 0 ? max_step : -max_step);
}

}  // namespace

const char* to_string(DrivingType type) noexcept {
  switch (type) {
    case DrivingType::kNoData:
      return "no-data";
    case DrivingType::kLaneChanging:
      return "lane-changing";
    case DrivingType::kLaneFollowing:
      return "lane-following";
    case DrivingType::kPlatooning:
      return "platooning";
  }
  return "unknown";
}

const char* to_string(EscPhase phase) noexcept {
  switch (phase) {
    case EscPhase::kArming:
      return "arming";
    case EscPhase::kNeutral:
      return "neutral";
    case EscPhase::kForward:
      return "forward";
    case EscPhase::kBraking:
      return "braking";
    case EscPhase::kReverseDwell:
      return "reverse-dwell";
    case EscPhase::kReverse:
      return "reverse";
  }
  return "unknown";
}

void ActuationConfig::validate() const {
  const SteeringConfig& s = steering;
  require_pulse(s.centre_pulse_us, "steering.centre_pulse_us");
  require_pulse(s.pulse_at_60_deg_us, "steering.pulse_at_60_deg_us");
  require_pulse(s.pulse_at_120_deg_us, "steering.pulse_at_120_deg_us");
  require((s.pulse_at_60_deg_us - s.centre_pulse_us) * (s.pulse_at_120_deg_us - s.centre_pulse_us) <
              0.0,
          "steering centre_pulse_us must lie strictly between pulse_at_60_deg_us and "
          "pulse_at_120_deg_us");
  require(std::isfinite(s.limit_deg) && s.limit_deg > 0.0 && s.limit_deg <= kSteeringLimitDeg,
          "steering.limit_deg must be in (0, 30] (the report limits steering to ±30°, the "
          "mechanical stop is ±35°), got " +
              std::to_string(s.limit_deg));
  require_positive(s.max_rate_deg_per_s, "steering.max_rate_deg_per_s");

  const EscConfig& e = esc;
  require_pulse(e.neutral_pulse_us, "esc.neutral_pulse_us");
  require_pulse(e.forward_start_pulse_us, "esc.forward_start_pulse_us");
  require_pulse(e.forward_max_pulse_us, "esc.forward_max_pulse_us");
  require_pulse(e.reverse_start_pulse_us, "esc.reverse_start_pulse_us");
  require_pulse(e.reverse_max_pulse_us, "esc.reverse_max_pulse_us");
  require(e.reverse_max_pulse_us < e.reverse_start_pulse_us &&
              e.reverse_start_pulse_us < e.neutral_pulse_us &&
              e.neutral_pulse_us < e.forward_start_pulse_us &&
              e.forward_start_pulse_us < e.forward_max_pulse_us,
          "esc pulses must be ordered reverse_max < reverse_start < neutral < forward_start < "
          "forward_max");
  require_positive(e.forward_max_speed_mps, "esc.forward_max_speed_mps");
  require_positive(e.reverse_max_speed_mps, "esc.reverse_max_speed_mps");
  require(std::isfinite(e.speed_deadband_mps) && e.speed_deadband_mps >= 0.0 &&
              e.speed_deadband_mps < std::min(e.forward_max_speed_mps, e.reverse_max_speed_mps),
          "esc.speed_deadband_mps must be >= 0 and below both top speeds");
  if (e.brake_before_reverse) {
    require_pulse(e.brake_pulse_us, "esc.brake_pulse_us");
    require(e.brake_pulse_us <= e.reverse_start_pulse_us,
            "esc.brake_pulse_us must be on the reverse side (<= reverse_start_pulse_us)");
    require(std::isfinite(e.brake_s) && e.brake_s >= 0.0, "esc.brake_s must be >= 0");
    require(std::isfinite(e.neutral_dwell_s) && e.neutral_dwell_s >= kMinNeutralDwellS,
            "esc.neutral_dwell_s must be >= 0.06 s (3 frames at 50 Hz) for the ESC to accept "
            "reverse, got " +
                std::to_string(e.neutral_dwell_s));
  }
  require_positive(e.max_accel_mps2, "esc.max_accel_mps2");
  require_positive(e.max_decel_mps2, "esc.max_decel_mps2");
  require(std::isfinite(e.arming_s) && e.arming_s >= 0.0, "esc.arming_s must be >= 0");
}

double steering_pulse_us(const SteeringConfig& c, double servo_deg) noexcept {
  const double half_range = kServoCentreDeg - 60.0;  // the calibration points sit at ±30°
  if (servo_deg >= kServoCentreDeg) {
    return c.centre_pulse_us +
           (servo_deg - kServoCentreDeg) / half_range * (c.pulse_at_120_deg_us - c.centre_pulse_us);
  }
  return c.centre_pulse_us +
         (kServoCentreDeg - servo_deg) / half_range * (c.pulse_at_60_deg_us - c.centre_pulse_us);
}

double steering_servo_deg_from_pulse(const SteeringConfig& c, double pulse_us) noexcept {
  const double half_range = kServoCentreDeg - 60.0;
  const double d = pulse_us - c.centre_pulse_us;
  const double right = c.pulse_at_120_deg_us - c.centre_pulse_us;
  if (d == 0.0) {
    return kServoCentreDeg;
  }
  if ((d > 0.0) == (right > 0.0)) {
    return kServoCentreDeg + d / right * half_range;
  }
  return kServoCentreDeg - d / (c.pulse_at_60_deg_us - c.centre_pulse_us) * half_range;
}

double throttle_pulse_us(const EscConfig& c, double speed_mps) noexcept {
  if (!(std::abs(speed_mps) > c.speed_deadband_mps)) {
    return c.neutral_pulse_us;
  }
  if (speed_mps > 0.0) {
    const double v = std::min(speed_mps, c.forward_max_speed_mps);
    return c.forward_start_pulse_us +
           (c.forward_max_pulse_us - c.forward_start_pulse_us) * v / c.forward_max_speed_mps;
  }
  const double v = std::min(-speed_mps, c.reverse_max_speed_mps);
  return c.reverse_start_pulse_us -
         (c.reverse_start_pulse_us - c.reverse_max_pulse_us) * v / c.reverse_max_speed_mps;
}

double speed_mps_from_throttle_pulse(const EscConfig& c, double pulse_us) noexcept {
  if (pulse_us >= c.forward_start_pulse_us) {
    const double v = (pulse_us - c.forward_start_pulse_us) /
                     (c.forward_max_pulse_us - c.forward_start_pulse_us) * c.forward_max_speed_mps;
    return std::min(v, c.forward_max_speed_mps);
  }
  if (pulse_us <= c.reverse_start_pulse_us) {
    const double v = (c.reverse_start_pulse_us - pulse_us) /
                     (c.reverse_start_pulse_us - c.reverse_max_pulse_us) * c.reverse_max_speed_mps;
    return -std::min(v, c.reverse_max_speed_mps);
  }
  return 0.0;  // inside the ESC's dead band
}

Actuator::Actuator(const ActuationConfig& config)
    : config_((config.validate(), config)), arming_left_s_(config.esc.arming_s) {}

ActuatorOutput Actuator::neutral_output(const ActuationConfig& config) noexcept {
  ActuatorOutput out;
  out.steering_pulse_us = config.steering.centre_pulse_us;
  out.throttle_pulse_us = config.esc.neutral_pulse_us;
  out.steering_servo_deg = kServoCentreDeg;
  out.speed_mps = 0.0;
  out.esc_phase = EscPhase::kNeutral;
  out.neutral = true;
  return out;
}

ActuatorOutput Actuator::neutral_tick(double dt_s) noexcept {
  steering_deg_ = kServoCentreDeg;
  speed_mps_ = 0.0;
  // The ESC sees neutral: that counts towards its brake → neutral → reverse dwell.
  neutral_time_s_ += dt_s;
  if (brake_done_ && neutral_time_s_ >= config_.esc.neutral_dwell_s) {
    reverse_armed_ = true;
  }
  if (arming_left_s_ > 0.0) {
    arming_left_s_ -= dt_s;
  }
  phase_ = arming_left_s_ > 0.0 ? EscPhase::kArming : EscPhase::kNeutral;
  ActuatorOutput out = neutral_output(config_);
  out.esc_phase = phase_;
  return out;
}

ActuatorOutput Actuator::hold_neutral(double dt_s) noexcept {
  ++counters_.faults;
  return neutral_tick(std::isfinite(dt_s) && dt_s > 0.0 ? dt_s : 0.0);
}

double Actuator::esc_pulse(double target_mps, double dt_s) noexcept {
  const EscConfig& e = config_.esc;
  const double db = e.speed_deadband_mps;
  const bool may_reverse = !e.brake_before_reverse || reverse_armed_;

  if (target_mps < -db && !may_reverse && speed_mps_ <= db) {
    // Reverse wanted but the ESC is in forward mode: brake, then neutral, then reverse. The speed
    // target is held at zero meanwhile so reverse ramps up from standstill once it engages.
    speed_mps_ = 0.0;
    if (!brake_done_) {
      phase_ = EscPhase::kBraking;
      brake_time_s_ += dt_s;
      if (brake_time_s_ >= e.brake_s) {
        brake_done_ = true;
        neutral_time_s_ = 0.0;
      }
      return e.brake_pulse_us;
    }
    phase_ = EscPhase::kReverseDwell;
    neutral_time_s_ += dt_s;
    if (neutral_time_s_ >= e.neutral_dwell_s) {
      reverse_armed_ = true;
    }
    return e.neutral_pulse_us;
  }

  if (speed_mps_ > db) {
    phase_ = EscPhase::kForward;
    reverse_armed_ = false;  // forward motion puts the ESC back in forward mode
    brake_done_ = false;
    brake_time_s_ = 0.0;
    neutral_time_s_ = 0.0;
  } else if (speed_mps_ < -db) {
    phase_ = EscPhase::kReverse;
    neutral_time_s_ = 0.0;
  } else {
    phase_ = EscPhase::kNeutral;
    neutral_time_s_ += dt_s;
    if (brake_done_ && neutral_time_s_ >= e.neutral_dwell_s) {
      reverse_armed_ = true;
    }
  }
  return throttle_pulse_us(e, speed_mps_);
}

ActuatorOutput Actuator::update(const DriveCommand& command, double dt_s) noexcept {
  DrivingType type = DrivingType::kNoData;
  const bool valid = std::isfinite(command.steering_servo_deg) &&
                     std::isfinite(command.speed_mps) && std::isfinite(dt_s) && dt_s >= 0.0 &&
                     driving_type_from_int(static_cast<int>(command.type), type);
  if (!valid) {
    ++counters_.invalid_commands;
    return neutral_tick(std::isfinite(dt_s) && dt_s > 0.0 ? dt_s : 0.0);
  }
  if (type == DrivingType::kNoData) {
    return neutral_tick(dt_s);
  }
  const DrivingTypeSpec& s = spec(type);
  const SteeringConfig& sc = config_.steering;
  const EscConfig& e = config_.esc;
  ActuatorOutput out;

  // Steering: Table 1 range ∩ ±limit, then the slew limit.
  const double lo = std::max(s.steering_min_servo_deg, kServoCentreDeg - sc.limit_deg);
  const double hi = std::min(s.steering_max_servo_deg, kServoCentreDeg + sc.limit_deg);
  const double steering_target = std::clamp(command.steering_servo_deg, lo, hi);
  if (steering_target != command.steering_servo_deg) {
    out.steering_limited = true;
    ++counters_.steering_clamps;
  }
  steering_deg_ =
      slew(steering_deg_, steering_target, sc.max_rate_deg_per_s * dt_s, out.rate_limited);

  // Speed: Table 1 range ∩ calibrated top speeds.
  double speed_target = std::clamp(command.speed_mps, s.speed_min_mps, s.speed_max_mps);
  speed_target = std::clamp(speed_target, -e.reverse_max_speed_mps, e.forward_max_speed_mps);
  if (speed_target != command.speed_mps) {
    out.speed_limited = true;
    ++counters_.speed_clamps;
  }

  if (arming_left_s_ > 0.0) {
    arming_left_s_ -= dt_s;
    speed_mps_ = 0.0;
    neutral_time_s_ += dt_s;
    phase_ = EscPhase::kArming;
    out.throttle_pulse_us = e.neutral_pulse_us;
  } else {
    const bool reverse_blocked = speed_target < -e.speed_deadband_mps && e.brake_before_reverse &&
                                 !reverse_armed_ && speed_mps_ <= e.speed_deadband_mps;
    if (!reverse_blocked) {
      // Away from zero (same sign, growing) → accel limit; towards or through zero → decel limit,
      // stopping at zero before changing direction.
      const bool growing = (speed_mps_ >= 0.0 && speed_target > speed_mps_) ||
                           (speed_mps_ <= 0.0 && speed_target < speed_mps_);
      if (growing) {
        speed_mps_ = slew(speed_mps_, speed_target, e.max_accel_mps2 * dt_s, out.rate_limited);
      } else {
        const bool crossing =
            (speed_mps_ > 0.0 && speed_target < 0.0) || (speed_mps_ < 0.0 && speed_target > 0.0);
        speed_mps_ = slew(speed_mps_, crossing ? 0.0 : speed_target, e.max_decel_mps2 * dt_s,
                          out.rate_limited);
      }
    }
    out.throttle_pulse_us = esc_pulse(speed_target, dt_s);
  }

  out.steering_servo_deg = steering_deg_;
  out.steering_pulse_us = steering_pulse_us(sc, steering_deg_);
  out.speed_mps = speed_mps_;
  out.esc_phase = phase_;
  return out;
}

}  // namespace adpilot::actuation
