// The simulator's switchable departures from the fitted model (`sim:` keys of config/sim.yaml,
// README "The simulated car"): without them the simulated plant is exactly the linear lateral
// model of eqs. (1)–(2) with white sensor noise, so the learner would only ever be tested against
// itself. Every effect is off by default; `realistic: true` fills the documented set below for
// every key that is not written in the same mapping. Plain data, no I/O.
#pragma once

namespace adpilot::runtime {

struct SimEffects {
  enum class Tyre { kLinear, kFiala };

  bool realistic = false;  // the realistic set filled the keys not written (for describe())
  // Servo: first-order lag of the road-wheel angle behind the command; 0 = off. [0, 1] s.
  double servo_time_constant_s = 0.0;
  // Tyres: linear F = C·α (eqs. (1)–(2)) or the Fiala brush model saturating at μ·F_z.
  Tyre tyre = Tyre::kLinear;
  double tyre_friction_mu = 0.8;  // (0, 2]
  // Gyro: constant bias plus an optional random walk of the bias. [-1, 1] rad/s, [0, 1].
  double gyro_bias_radps = 0.0;
  double gyro_bias_walk_radps_per_sqrt_s = 0.0;
  // Marvelmind: first-order Gauss–Markov (AR(1)) position error with position_noise_m as its
  // stationary σ (0 = white), independent dropouts, optionally in bursts. [0, 10] s, [0, 1),
  // [0, 10] s.
  double position_noise_correlation_s = 0.0;
  double position_dropout_probability = 0.0;
  double position_dropout_burst_s = 0.0;
  // Lateral disturbances: a Gauss–Markov side force (σ, τ) and a white yaw disturbance of the
  // floor (σ of the yaw-rate change it causes over one control period). [0, 100] N, (0, 10] s,
  // [0, 10] rad/s.
  double lateral_gust_n = 0.0;
  double lateral_gust_time_constant_s = 0.5;
  double floor_roughness_radps = 0.0;

  bool plant_effects() const noexcept {
    return servo_time_constant_s > 0.0 || tyre == Tyre::kFiala || lateral_gust_n > 0.0 ||
           floor_roughness_radps > 0.0;
  }
  bool sensor_effects() const noexcept {
    return gyro_bias_radps != 0.0 || gyro_bias_walk_radps_per_sqrt_s > 0.0 ||
           position_noise_correlation_s > 0.0 || position_dropout_probability > 0.0;
  }
  bool any() const noexcept { return plant_effects() || sensor_effects(); }
};

// The realistic set for a 1:10 car on a lab floor (`realistic: true`).
namespace realistic {
// A hobby steering servo (≈ 0.1 s per 60° unloaded; the first-order fit of its small-signal step
// response is ≈ 0.05 s).
inline constexpr double kServoTimeConstantS = 0.05;
inline constexpr SimEffects::Tyre kTyre = SimEffects::Tyre::kFiala;
inline constexpr double kTyreFrictionMu = 0.8;  // rubber on a sealed concrete or vinyl floor
// A MEMS gyro after the start-up calibration: 0.005 rad/s (0.29 °/s) residual bias drifting as a
// random walk of 1e-4 rad/s/√s, white noise 0.002 rad/s per 100 Hz sample.
inline constexpr double kGyroBiasRadps = 0.005;
inline constexpr double kGyroBiasWalkRadpsPerSqrtS = 1e-4;
inline constexpr double kGyroNoiseRadps = 0.002;
// Marvelmind indoor GPS: ±2 cm (1σ) errors correlated over ≈ 0.2 s (the modem's filtering),
// 5 % of the fixes lost (ultrasound occluded), single fixes, each written 50 ms after it was
// measured.
inline constexpr double kPositionNoiseM = 0.02;
inline constexpr double kPositionNoiseCorrelationS = 0.2;
inline constexpr double kPositionDropoutProbability = 0.05;
inline constexpr double kPositionDropoutBurstS = 0.0;
inline constexpr double kPositionLatencyS = 0.05;
// Small disturbances: a 0.05 N side force (0.17 % of the car's weight) correlated over 0.5 s,
// floor unevenness kicking the yaw rate by 0.01 rad/s per control period.
inline constexpr double kLateralGustN = 0.05;
inline constexpr double kLateralGustTimeConstantS = 0.5;
inline constexpr double kFloorRoughnessRadps = 0.01;

// The whole realistic set, every effect at its value (what `realistic: true` gives when no key is
// written).
inline SimEffects realistic_effects() {
  SimEffects e;
  e.realistic = true;
  e.servo_time_constant_s = kServoTimeConstantS;
  e.tyre = kTyre;
  e.tyre_friction_mu = kTyreFrictionMu;
  e.gyro_bias_radps = kGyroBiasRadps;
  e.gyro_bias_walk_radps_per_sqrt_s = kGyroBiasWalkRadpsPerSqrtS;
  e.position_noise_correlation_s = kPositionNoiseCorrelationS;
  e.position_dropout_probability = kPositionDropoutProbability;
  e.position_dropout_burst_s = kPositionDropoutBurstS;
  e.lateral_gust_n = kLateralGustN;
  e.lateral_gust_time_constant_s = kLateralGustTimeConstantS;
  e.floor_roughness_radps = kFloorRoughnessRadps;
  return e;
}

}  // namespace realistic

}  // namespace adpilot::runtime
