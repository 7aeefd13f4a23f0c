// The actuation stage: a driving type with a steering angle (servo degrees) and a speed (m/s) in,
// clamped, rate-limited servo and ESC pulse widths (µs) out. It knows the car's calibration and
// the Traxxas ESC's brake → neutral → reverse rule; it knows nothing of the PWM chip or the bus.
// The neutral values here are what every fault drives the outputs to.
// Pure and deterministic: time enters as the tick length dt_s.
#pragma once

#include <cstdint>

#include "adpilot/actuation/driving_type.hpp"

namespace adpilot::actuation {

// Steering servo: a three-point calibration per car, piecewise linear between the points
// (pca9685.md §5.3: the linkage is not linear, calibrate full left, centre, full right).
struct SteeringConfig {
  double centre_pulse_us = 1500.0;  // servo 90°: wheels straight (trim)
  double pulse_at_60_deg_us = 1167.0;  // servo 60° (−30°); may be above centre for a reversed servo
  double pulse_at_120_deg_us = 1833.0;   // servo 120° (+30°)
  double limit_deg = kSteeringLimitDeg;  // |servo − 90| allowed, <= 30 (mechanical stop at 35)
  double max_rate_deg_per_s = 360.0;     // slew limit (the TRX-4 has no servo saver)
};

// ESC throttle, open loop: speed → pulse from a bench calibration. Forward and reverse each map
// linearly from the pulse where the car starts to move (the edge of the ESC's dead band) to the
// pulse reaching the calibrated top speed.
struct EscConfig {
  double neutral_pulse_us = 1500.0;
  double forward_start_pulse_us = 1560.0;
  double forward_max_pulse_us = 1700.0;
  double forward_max_speed_mps = 1.0;  // speed measured at forward_max_pulse_us
  double reverse_start_pulse_us = 1440.0;
  double reverse_max_pulse_us = 1300.0;
  double reverse_max_speed_mps = 0.5;  // speed measured at reverse_max_pulse_us
  double speed_deadband_mps = 0.02;    // |speed| below this is neutral
  // Traxxas ESCs brake on the first reverse pulse after forward motion and reverse only after
  // neutral (pca9685.md §5.2): brake for brake_s, neutral for neutral_dwell_s (>= 3 frames at
  // 50 Hz), then reverse. false for an ESC in a forward/reverse (no brake) profile.
  bool brake_before_reverse = true;
  double brake_pulse_us = 1300.0;
  double brake_s = 0.3;
  double neutral_dwell_s = 0.1;
  double max_accel_mps2 = 1.0;  // speed slew away from zero
  double max_decel_mps2 = 3.0;  // speed slew towards zero
  double arming_s = 1.0;        // neutral held at start so the ESC arms (Donkeycar waits 1 s)
};

struct ActuationConfig {
  SteeringConfig steering;
  EscConfig esc;
  // Throws std::invalid_argument naming the field: pulses outside 800-2200 µs or out of order,
  // a steering limit above 30°, a neutral dwell below 60 ms, non-positive rates...
  void validate() const;
};

struct DriveCommand {
  DrivingType type = DrivingType::kNoData;
  double steering_servo_deg = kServoCentreDeg;  // Table 1 units: 90 = straight
  double speed_mps = 0.0;                       // negative = reverse
};

enum class EscPhase : std::uint8_t {
  kArming,  // holding neutral after start
  kNeutral,
  kForward,
  kBraking,       // reverse asked while the ESC is in forward mode: brake pulse
  kReverseDwell,  // neutral between brake and reverse
  kReverse,
};
const char* to_string(EscPhase phase) noexcept;

struct ActuatorOutput {
  double steering_pulse_us = 1500.0;
  double throttle_pulse_us = 1500.0;
  double steering_servo_deg = kServoCentreDeg;  // after limits and slew
  double speed_mps = 0.0;                       // speed target after limits and slew
  EscPhase esc_phase = EscPhase::kNeutral;
  bool steering_limited = false;  // the command was clamped (type range or ±limit)
  bool speed_limited = false;
  bool rate_limited = false;  // steering or speed slew was active
  bool neutral = false;       // forced neutral: type 0, bad input or a fault
};

struct ActuatorCounters {
  std::uint32_t invalid_commands = 0;  // non-finite values
  std::uint32_t faults = 0;            // hold_neutral() calls
  std::uint32_t steering_clamps = 0;
  std::uint32_t speed_clamps = 0;
};

// Pure calibration maps (no state, no limits beyond the calibrated range).
// Servo degrees → pulse, piecewise linear through (60, p60), (90, centre), (120, p120); servo
// degrees outside 60..120 extrapolate. Real-time safe.
double steering_pulse_us(const SteeringConfig& config, double servo_deg) noexcept;
double steering_servo_deg_from_pulse(const SteeringConfig& config, double pulse_us) noexcept;
// Speed → pulse for an ESC already in the right mode (forward or reverse armed); |speed| below
// the dead band gives neutral. Speeds beyond the calibrated maxima are clamped to them.
double throttle_pulse_us(const EscConfig& config, double speed_mps) noexcept;
double speed_mps_from_throttle_pulse(const EscConfig& config, double pulse_us) noexcept;

class Actuator {
 public:
  // Validates (throws std::invalid_argument). Starts centred, neutral, arming.
  explicit Actuator(const ActuationConfig& config);

  // One tick: clamps the command to its driving type's Table 1 ranges, the ±limit and the
  // calibrated speeds, slews steering and speed, runs the ESC reverse sequence, maps to pulses.
  // Type 0 or any non-finite value → neutral at once (no slew). Never throws or allocates.
  ActuatorOutput update(const DriveCommand& command, double dt_s) noexcept;

  // A fault anywhere in the loop: steering 90 and throttle neutral at once, slew state reset so
  // recovery ramps up from standstill. Real-time safe.
  ActuatorOutput hold_neutral(double dt_s) noexcept;

  // The neutral pulses (type 0): what the outputs are set to on any fault, at start and at exit.
  static ActuatorOutput neutral_output(const ActuationConfig& config) noexcept;

  const ActuatorCounters& counters() const noexcept { return counters_; }
  const ActuationConfig& config() const noexcept { return config_; }
  EscPhase esc_phase() const noexcept { return phase_; }

 private:
  double esc_pulse(double target_mps, double dt_s) noexcept;
  ActuatorOutput neutral_tick(double dt_s) noexcept;

  ActuationConfig config_;
  double steering_deg_ = kServoCentreDeg;  // current (slewed) servo degrees
  double speed_mps_ = 0.0;                 // current (slewed) speed target
  double arming_left_s_;
  EscPhase phase_ = EscPhase::kArming;
  bool reverse_armed_ = false;  // the ESC has seen brake + neutral: the next reverse pulse reverses
  bool brake_done_ = false;
  double brake_time_s_ = 0.0;
  double neutral_time_s_ = 0.0;
  ActuatorCounters counters_;
};

}  // namespace adpilot::actuation
