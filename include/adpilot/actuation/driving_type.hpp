// The driving types of the report's Table 1 ("Driving Type Specification"): what the controllers
// ask the motor/servo stage for, with the steering (servo degrees, 90 = centre) and speed ranges
// each type allows. Type 0 is also the failsafe: steering 90, speed 0. Type 3 is ours, not the
// report's: platooning (part 3 after the lane change) needs the lane-following steering range
// with a variable speed 0..0.5 m/s, which Table 1's fixed 0.5 m/s of type 2 does not allow.
#pragma once

#include <cstdint>

namespace adpilot::actuation {

enum class DrivingType : std::uint8_t {
  kNoData = 0,         // no data / fault: steering 90, speed 0
  kLaneChanging = 1,   // steering 60-120, speed -0.3-0.3 m/s
  kLaneFollowing = 2,  // steering 60-120, speed 0.5 m/s
  kPlatooning = 3,     // (extension) steering 60-120, speed 0-0.5 m/s behind a V2V leader
};

// Servo degrees: 90 is straight ahead; Table 1's 60-120 is ±30° about it.
constexpr double kServoCentreDeg = 90.0;
// The report (§2.2.4.1): "The maximum steering angle is ±35 degrees, but for safety, it is
// limited to 30 degrees to prevent the wheels from contacting the body frame."
constexpr double kSteeringLimitDeg = 30.0;
constexpr double kMechanicalSteeringLimitDeg = 35.0;

struct DrivingTypeSpec {
  DrivingType type;
  const char* purpose;
  double steering_min_servo_deg;
  double steering_max_servo_deg;
  double speed_min_mps;
  double speed_max_mps;
};

// Table 1, row by row.
constexpr DrivingTypeSpec kDrivingTypes[] = {
    {DrivingType::kNoData, "no data", 90.0, 90.0, 0.0, 0.0},
    {DrivingType::kLaneChanging, "lane changing", 60.0, 120.0, -0.3, 0.3},
    {DrivingType::kLaneFollowing, "lane following", 60.0, 120.0, 0.5, 0.5},
    {DrivingType::kPlatooning, "platoon following (extension)", 60.0, 120.0, 0.0, 0.5},
};

constexpr const DrivingTypeSpec& spec(DrivingType type) noexcept {
  return kDrivingTypes[static_cast<int>(type) <= 3 ? static_cast<int>(type) : 0];
}

// The wire value (the report's UDP "driving mode" field) → a type; false for unknown values,
// which the actuator treats as type 0.
constexpr bool driving_type_from_int(int value, DrivingType& type) noexcept {
  if (value < 0 || value > 3) {
    return false;
  }
  type = static_cast<DrivingType>(value);
  return true;
}

// Steering angle about centre (deg, the control input δ) ↔ servo degrees of Table 1.
constexpr double servo_deg_from_steering_deg(double steering_deg) noexcept {
  return kServoCentreDeg + steering_deg;
}
constexpr double steering_deg_from_servo_deg(double servo_deg) noexcept {
  return servo_deg - kServoCentreDeg;
}

const char* to_string(DrivingType type) noexcept;

}  // namespace adpilot::actuation
