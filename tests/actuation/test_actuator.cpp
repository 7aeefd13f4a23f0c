// Actuation: Table 1 of the report (driving types, ranges), the calibration maps (table + round
// trip), limits and slew, neutral on faults, and the Traxxas brake → neutral → reverse rule
// checked against an independent little ESC model written from pca9685.md §5.2.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/actuation/driving_type.hpp"
#include "adpilot/alloc/counter.hpp"

using namespace adpilot::actuation;

namespace {
ActuationConfig no_arming() {
  ActuationConfig c;
  c.esc.arming_s = 0.0;
  return c;
}

// Runs `ticks` updates of `dt` with one command; returns the last output.
ActuatorOutput run(Actuator& a, const DriveCommand& cmd, int ticks, double dt = 0.02) {
  ActuatorOutput out;
  for (int i = 0; i < ticks; ++i) {
    out = a.update(cmd, dt);
  }
  return out;
}

// A Traxxas-style ESC seen from its signal only (pca9685.md §5.2): in forward mode a reverse
// pulse brakes; after braking, neutral for >= 3 frames (60 ms at 50 Hz) arms reverse; a forward
// pulse returns it to forward mode. Reports what the motor does.
class EscModel {
 public:
  enum class Motor { kStopped, kForward, kBraking, kReverse };
  EscModel(double neutral_low, double neutral_high) : low_(neutral_low), high_(neutral_high) {}
  Motor feed(double pulse_us, double dt) {
    if (pulse_us > high_) {
      reverse_mode_ = false;
      braked_ = false;
      return Motor::kForward;
    }
    if (pulse_us >= low_) {
      neutral_s_ += dt;
      if (braked_ && neutral_s_ >= 0.06 - 1e-9) {
        reverse_mode_ = true;
      }
      return Motor::kStopped;
    }
    neutral_s_ = 0.0;
    if (reverse_mode_) {
      return Motor::kReverse;
    }
    braked_ = true;
    return Motor::kBraking;
  }

 private:
  double low_, high_;
  bool reverse_mode_ = false;
  bool braked_ = false;
  double neutral_s_ = 0.0;
};
}  // namespace

TEST_CASE("Table 1: the three driving types and their ranges", "[actuation]") {
  const DrivingTypeSpec& t0 = spec(DrivingType::kNoData);
  CHECK(t0.steering_min_servo_deg == 90.0);
  CHECK(t0.steering_max_servo_deg == 90.0);
  CHECK(t0.speed_min_mps == 0.0);
  CHECK(t0.speed_max_mps == 0.0);
  const DrivingTypeSpec& t1 = spec(DrivingType::kLaneChanging);
  CHECK(t1.steering_min_servo_deg == 60.0);
  CHECK(t1.steering_max_servo_deg == 120.0);
  CHECK(t1.speed_min_mps == -0.3);
  CHECK(t1.speed_max_mps == 0.3);
  const DrivingTypeSpec& t2 = spec(DrivingType::kLaneFollowing);
  CHECK(t2.steering_min_servo_deg == 60.0);
  CHECK(t2.steering_max_servo_deg == 120.0);
  CHECK(t2.speed_min_mps == 0.5);
  CHECK(t2.speed_max_mps == 0.5);

  DrivingType t = DrivingType::kNoData;
  CHECK(driving_type_from_int(2, t));
  CHECK(t == DrivingType::kLaneFollowing);
  const DrivingTypeSpec& t3 = spec(DrivingType::kPlatooning);  // our extension
  CHECK(t3.steering_min_servo_deg == 60.0);
  CHECK(t3.steering_max_servo_deg == 120.0);
  CHECK(t3.speed_min_mps == 0.0);
  CHECK(t3.speed_max_mps == 0.5);
  CHECK(driving_type_from_int(3, t));
  CHECK(t == DrivingType::kPlatooning);
  CHECK_FALSE(driving_type_from_int(4, t));
  CHECK_FALSE(driving_type_from_int(-1, t));
  CHECK(servo_deg_from_steering_deg(-30.0) == 60.0);
  CHECK(steering_deg_from_servo_deg(120.0) == 30.0);
  CHECK(kSteeringLimitDeg < kMechanicalSteeringLimitDeg);
}

TEST_CASE("type 0 (no data) is neutral whatever else the command says", "[actuation]") {
  Actuator a(no_arming());
  const auto out = a.update({DrivingType::kNoData, 120.0, 0.3}, 0.02);
  CHECK(out.neutral);
  CHECK(out.steering_servo_deg == 90.0);
  CHECK(out.steering_pulse_us == 1500.0);
  CHECK(out.throttle_pulse_us == 1500.0);
  CHECK(out.speed_mps == 0.0);
}

TEST_CASE("steering map: three calibration points, piecewise linear, round trip", "[actuation]") {
  SteeringConfig c;
  c.centre_pulse_us = 1520.0;  // an asymmetric, trimmed calibration
  c.pulse_at_60_deg_us = 1150.0;
  c.pulse_at_120_deg_us = 1850.0;
  CHECK(steering_pulse_us(c, 90.0) == 1520.0);
  CHECK(steering_pulse_us(c, 60.0) == 1150.0);
  CHECK(steering_pulse_us(c, 120.0) == 1850.0);
  CHECK(steering_pulse_us(c, 75.0) == Approx((1150.0 + 1520.0) / 2));
  CHECK(steering_pulse_us(c, 105.0) == Approx((1520.0 + 1850.0) / 2));
  for (double deg = 60.0; deg <= 120.0; deg += 0.25) {
    REQUIRE(steering_servo_deg_from_pulse(c, steering_pulse_us(c, deg)) == Approx(deg));
  }
  // A servo mounted the other way round: the calibration carries the direction.
  SteeringConfig r;
  r.pulse_at_60_deg_us = 1833.0;
  r.pulse_at_120_deg_us = 1167.0;
  CHECK(steering_pulse_us(r, 60.0) == 1833.0);
  CHECK(steering_pulse_us(r, 100.0) == Approx(1500.0 - 333.0 / 3));
  for (double deg = 60.0; deg <= 120.0; deg += 0.25) {
    REQUIRE(steering_servo_deg_from_pulse(r, steering_pulse_us(r, deg)) == Approx(deg));
  }
}

TEST_CASE("throttle map: dead band, forward and reverse lines, round trip", "[actuation]") {
  EscConfig e;  // neutral 1500, forward 1560..1700 for 0..1 m/s, reverse 1440..1300 for 0..0.5
  CHECK(throttle_pulse_us(e, 0.0) == 1500.0);
  CHECK(throttle_pulse_us(e, 0.019) == 1500.0);
  CHECK(throttle_pulse_us(e, -0.019) == 1500.0);
  CHECK(throttle_pulse_us(e, 0.5) == Approx(1630.0));
  CHECK(throttle_pulse_us(e, 1.0) == Approx(1700.0));
  CHECK(throttle_pulse_us(e, 5.0) == Approx(1700.0));  // clamped to the calibrated top speed
  CHECK(throttle_pulse_us(e, -0.25) == Approx(1370.0));
  CHECK(throttle_pulse_us(e, -0.5) == Approx(1300.0));
  CHECK(throttle_pulse_us(e, std::nan("")) == 1500.0);
  for (double v = -0.5; v <= 1.0; v += 0.01) {
    if (std::abs(v) <= e.speed_deadband_mps) {
      continue;
    }
    REQUIRE(speed_mps_from_throttle_pulse(e, throttle_pulse_us(e, v)) == Approx(v));
  }
  CHECK(speed_mps_from_throttle_pulse(e, 1520.0) == 0.0);
}

TEST_CASE("lane changing clamps steering to 60-120 and speed to ±0.3", "[actuation]") {
  Actuator a(no_arming());
  auto out = run(a, {DrivingType::kLaneChanging, 130.0, 0.8}, 100);
  CHECK(out.steering_limited);
  CHECK(out.speed_limited);
  CHECK(out.steering_servo_deg == 120.0);
  CHECK(out.steering_pulse_us == Approx(1833.0));
  CHECK(out.speed_mps == Approx(0.3));
  CHECK(out.throttle_pulse_us == Approx(1560.0 + 140.0 * 0.3));
  out = run(a, {DrivingType::kLaneChanging, 10.0, 0.0}, 100);
  CHECK(out.steering_servo_deg == 60.0);
  CHECK(a.counters().steering_clamps >= 200);
}

TEST_CASE("lane following drives at 0.5 m/s", "[actuation]") {
  Actuator a(no_arming());
  const auto out = run(a, {DrivingType::kLaneFollowing, 95.0, 0.2}, 100);
  CHECK(out.speed_mps == Approx(0.5));
  CHECK(out.throttle_pulse_us == Approx(1630.0));
  CHECK(out.steering_servo_deg == 95.0);
  CHECK_FALSE(out.steering_limited);
}

TEST_CASE("a tighter steering limit narrows Table 1's range", "[actuation]") {
  ActuationConfig c = no_arming();
  c.steering.limit_deg = 25.0;
  Actuator a(c);
  const auto out = run(a, {DrivingType::kLaneChanging, 60.0, 0.0}, 100);
  CHECK(out.steering_servo_deg == 65.0);
}

TEST_CASE("steering and speed are slew limited", "[actuation]") {
  ActuationConfig c = no_arming();
  c.steering.max_rate_deg_per_s = 360.0;
  c.esc.max_accel_mps2 = 1.0;
  Actuator a(c);
  auto out = a.update({DrivingType::kLaneChanging, 120.0, 0.3}, 0.01);
  CHECK(out.rate_limited);
  CHECK(out.steering_servo_deg == Approx(93.6));
  CHECK(out.speed_mps == Approx(0.01));
  int ticks = 1;
  while (out.steering_servo_deg < 120.0 && ticks < 100) {
    out = a.update({DrivingType::kLaneChanging, 120.0, 0.3}, 0.01);
    ++ticks;
  }
  CHECK(ticks == 9);  // ceil(30° / 3.6°)
  out = run(a, {DrivingType::kLaneChanging, 120.0, 0.3}, 25, 0.01);
  CHECK(out.speed_mps == Approx(0.3));  // 0.3 m/s after 0.3 s at 1 m/s²
}

TEST_CASE("the ESC is held at neutral while it arms, steering moves at once", "[actuation]") {
  ActuationConfig c;
  c.esc.arming_s = 1.0;
  Actuator a(c);
  ActuatorOutput out;
  for (int i = 0; i < 49; ++i) {
    out = a.update({DrivingType::kLaneFollowing, 100.0, 0.5}, 0.02);
    REQUIRE(out.throttle_pulse_us == 1500.0);
    REQUIRE(out.esc_phase == EscPhase::kArming);
  }
  CHECK(out.steering_servo_deg == 100.0);
  out = run(a, {DrivingType::kLaneFollowing, 100.0, 0.5}, 5);  // arming over, ramping up
  CHECK(out.esc_phase == EscPhase::kForward);
  CHECK(out.throttle_pulse_us > 1560.0);
}

TEST_CASE("reverse follows brake → neutral → reverse, and the ESC model accepts it",
          "[actuation]") {
  const ActuationConfig c = no_arming();
  Actuator a(c);
  EscModel esc(c.esc.reverse_start_pulse_us, c.esc.forward_start_pulse_us);
  std::vector<EscPhase> phases;
  std::vector<EscModel::Motor> motor;
  auto drive = [&](double speed, int ticks) {
    for (int i = 0; i < ticks; ++i) {
      const auto out = a.update({DrivingType::kLaneChanging, 90.0, speed}, 0.02);
      phases.push_back(out.esc_phase);
      motor.push_back(esc.feed(out.throttle_pulse_us, 0.02));
    }
  };
  drive(0.3, 50);
  CHECK(motor.back() == EscModel::Motor::kForward);
  phases.clear();
  motor.clear();
  drive(-0.3, 100);  // 2 s of "reverse, please"

  // Phases come in order: forward (slowing) → braking → reverse dwell → reverse.
  auto first = [&](EscPhase p) {
    for (std::size_t i = 0; i < phases.size(); ++i) {
      if (phases[i] == p) {
        return static_cast<int>(i);
      }
    }
    return -1;
  };
  const int braking = first(EscPhase::kBraking);
  const int dwell = first(EscPhase::kReverseDwell);
  const int reverse = first(EscPhase::kReverse);
  REQUIRE(braking >= 0);
  REQUIRE(dwell > braking);
  REQUIRE(reverse > dwell);
  CHECK((dwell - braking) * 0.02 == Approx(c.esc.brake_s).margin(0.021));
  CHECK((reverse - dwell) * 0.02 >= 0.06);  // >= 3 frames of neutral
  // The ESC model reverses exactly when the actuator says so, and never before.
  for (std::size_t i = 0; i < motor.size(); ++i) {
    INFO("tick " << i);
    CHECK((motor[i] == EscModel::Motor::kReverse) == (phases[i] == EscPhase::kReverse));
  }
  CHECK(motor.back() == EscModel::Motor::kReverse);
  const auto out = a.update({DrivingType::kLaneChanging, 90.0, -0.3}, 0.02);
  CHECK(out.speed_mps == Approx(-0.3));
  CHECK(out.throttle_pulse_us == Approx(1440.0 - 140.0 * 0.6));

  // Reverse → stop → reverse again: still in reverse mode, no second brake.
  phases.clear();
  drive(0.0, 10);
  drive(-0.2, 20);
  CHECK(first(EscPhase::kBraking) == -1);
  CHECK(phases.back() == EscPhase::kReverse);
  // Forward again puts the ESC in forward mode: the next reverse brakes first.
  drive(0.3, 50);
  phases.clear();
  drive(-0.2, 50);
  CHECK(first(EscPhase::kBraking) >= 0);
}

TEST_CASE("an ESC profile without brake reverses straight from standstill", "[actuation]") {
  ActuationConfig c = no_arming();
  c.esc.brake_before_reverse = false;
  Actuator a(c);
  const auto out = a.update({DrivingType::kLaneChanging, 90.0, -0.3}, 0.1);
  CHECK(out.esc_phase == EscPhase::kReverse);
  CHECK(out.throttle_pulse_us < c.esc.reverse_start_pulse_us);
}

TEST_CASE("faults and bad input go to neutral at once, recovery ramps from standstill",
          "[actuation]") {
  const ActuationConfig c = no_arming();
  Actuator a(c);
  auto out = run(a, {DrivingType::kLaneFollowing, 110.0, 0.5}, 100);
  REQUIRE(out.speed_mps == Approx(0.5));

  out = a.hold_neutral(0.02);
  CHECK(out.neutral);
  CHECK(out.steering_pulse_us == c.steering.centre_pulse_us);  // no slew on the way to safe
  CHECK(out.throttle_pulse_us == c.esc.neutral_pulse_us);
  CHECK(a.counters().faults == 1);
  out = a.update({DrivingType::kLaneFollowing, 110.0, 0.5}, 0.02);
  CHECK(out.speed_mps == Approx(0.02));  // ramping again at 1 m/s²

  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const DriveCommand& bad :
       {DriveCommand{DrivingType::kLaneChanging, nan, 0.1},
        DriveCommand{DrivingType::kLaneChanging, 90.0, std::numeric_limits<double>::infinity()},
        DriveCommand{static_cast<DrivingType>(7), 90.0, 0.1}}) {
    out = a.update(bad, 0.02);
    CHECK(out.neutral);
    CHECK(out.throttle_pulse_us == 1500.0);
    CHECK(out.steering_pulse_us == 1500.0);
  }
  out = a.update({DrivingType::kLaneChanging, 90.0, 0.1}, nan);
  CHECK(out.neutral);
  CHECK(a.counters().invalid_commands == 4);

  const auto n = Actuator::neutral_output(c);
  CHECK(n.steering_pulse_us == 1500.0);
  CHECK(n.throttle_pulse_us == 1500.0);
}

TEST_CASE("configuration is validated with messages that name the field", "[actuation]") {
  auto message = [](const ActuationConfig& c) {
    try {
      c.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ActuationConfig c;
  CHECK(message(c).empty());
  c.steering.limit_deg = 35.0;
  CHECK(message(c).find("limit_deg") != std::string::npos);
  c = {};
  c.steering.centre_pulse_us = 1900.0;
  CHECK(message(c).find("strictly between") != std::string::npos);
  c = {};
  c.esc.forward_start_pulse_us = 1490.0;
  CHECK(message(c).find("ordered") != std::string::npos);
  c = {};
  c.esc.neutral_dwell_s = 0.03;
  CHECK(message(c).find("neutral_dwell_s") != std::string::npos);
  c = {};
  c.esc.forward_max_pulse_us = 2500.0;
  CHECK(message(c).find("800-2200") != std::string::npos);
  c = {};
  c.esc.max_accel_mps2 = 0.0;
  CHECK_THROWS_AS(Actuator(c), std::invalid_argument);
}

TEST_CASE("update does not allocate", "[actuation]") {
  Actuator a(ActuationConfig{});
  std::size_t allocations = 0;
  {
    adpilot::alloc::AllocationCounter counter;
    for (int i = 0; i < 1000; ++i) {
      const double s = std::sin(i * 0.01);
      (void)a.update({DrivingType::kLaneChanging, 90.0 + 40.0 * s, 0.4 * s}, 0.02);
      if (i % 100 == 0) {
        (void)a.hold_neutral(0.02);
      }
    }
    allocations = counter.count();
  }
  CHECK(allocations == 0);
}
