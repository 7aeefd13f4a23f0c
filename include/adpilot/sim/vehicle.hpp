// The simulated car for `adpilotd --sim`: a straight road along the map's +X axis, the lateral
// error dynamics of eqs. (1)–(2) about the line Y = 0 (Rajamani's bicycle model in error
// coordinates; state [Y, Ẏ, ψ, ω], input front steering δ in rad, + = left), discretised exactly
// (zero-order hold) or with forward Euler, and a first-order lag of the speed behind the ESC
// command. Pure and deterministic: time enters as the step length.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "adpilot/model/lateral.hpp"

namespace adpilot::sim {

struct VehicleState {
  double x_m = 0.0;             // map X (along the road)
  double y_m = 0.0;             // map Y (+ = left of travel)
  double heading_rad = 0.0;     // ψ, 0 = along +X, + = counter-clockwise (left)
  double y_rate_mps = 0.0;      // Ẏ as in eq. (2): the rate of the lateral error
  double yaw_rate_radps = 0.0;  // ω = ψ̇
  double speed_mps = 0.0;       // V_x
};

// Below this speed the car has no lateral dynamics (the model divides by V_x; model::validate's
// lower bound): Y and ψ hold, Ẏ = ω = 0. Reverse driving is longitudinal only as well.
inline constexpr double kMinLateralSpeedMps = 0.01;

class SimVehicle {
 public:
  // `car` gives the physical parameters (its speed_mps and sample_time_s are ignored: the
  // vehicle's own speed and the step length are used). Throws std::invalid_argument when the
  // parameters (at a valid speed) or the time constant (>= 0; 0 = the speed jumps to the
  // command) are invalid.
  SimVehicle(const model::LateralParams& car, model::Discretisation plant,
             double speed_time_constant_s);

  // Puts the car at a pose with a speed; lateral rates zero, speed command = speed.
  void reset(double x_m, double y_m, double heading_rad, double speed_mps) noexcept;
  void set_state(const VehicleState& state) noexcept { state_ = state; }

  // Advances dt_s > 0 with steering δ (rad, + = left) and the speed command held over the step.
  // Lateral: x ← A(V)·x + B(V)·δ with V the speed at the start of the step (the discrete model
  // for (V, dt) is cached; a new pair recomputes it with fixed-size matrices). No allocation.
  // Longitudinal: X += V·cos ψ·dt (ψ at the start of the step); V follows the command with the
  // exact first-order-lag step V ← V_cmd + (V − V_cmd)·exp(−dt/τ).
  void step(double steering_rad, double commanded_speed_mps, double dt_s);

  const VehicleState& state() const noexcept { return state_; }
  // Lateral error state about a lane centre line at map Y = centre_y_m, estimation's kModelYLeft
  // convention: x1 = Y − y_c, x2 = Ẏ, x3 = ψ, x4 = ω. RT-safe.
  Eigen::Vector4d lateral_state(double centre_y_m) const noexcept;
  // Mean accelerations over the last step: along the car (V̇) and sideways (Ẍ of x1 = Ẏ's rate,
  // which on a straight road is the inertial lateral acceleration ÿ + V·ψ̇ of the body).
  double longitudinal_accel_mps2() const noexcept { return longitudinal_accel_mps2_; }
  double lateral_accel_mps2() const noexcept { return lateral_accel_mps2_; }

  const model::LateralParams& car() const noexcept { return car_; }
  model::Discretisation plant() const noexcept { return plant_; }
  // How often the discrete model was (re)computed (cache misses), for the bench.
  std::uint64_t model_computations() const noexcept { return model_computations_; }

 private:
  struct CacheEntry {
    bool used = false;
    double speed_mps = 0.0;
    double dt_s = 0.0;
    model::LateralModel model;
  };
  const model::LateralModel& model_for(double speed_mps, double dt_s);

  model::LateralParams car_;
  model::Discretisation plant_;
  double speed_time_constant_s_;
  VehicleState state_;
  std::array<CacheEntry, 4> cache_{};  // small: a full substep and the odd split steps
  std::size_t next_slot_ = 0;
  std::uint64_t model_computations_ = 0;
  double longitudinal_accel_mps2_ = 0.0;
  double lateral_accel_mps2_ = 0.0;
};

}  // namespace adpilot::sim
