// The simulated car for `adpilotd --sim`: a straight road along the map's +X axis, the lateral
// error dynamics of eqs. (1)–(2) about the line Y = 0 (Rajamani's bicycle model in error
// coordinates; state [Y, Ẏ, ψ, ω], input front steering δ in rad, + = left), discretised exactly
// (zero-order hold) or with forward Euler, and a first-order lag of the speed behind the ESC
// command. Optional effects (effects.hpp, all off by default) make it differ from that model: a
// servo lag of the road wheel, Fiala brush-model tyres, additive lateral disturbances. Pure and
// deterministic: time enters as the step length.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "adpilot/model/lateral.hpp"
#include "adpilot/sim/effects.hpp"

namespace adpilot::sim {

struct VehicleState {
  double x_m = 0.0;             // map X (along the road)
  double y_m = 0.0;             // map Y (+ = left of travel)
  double heading_rad = 0.0;     // ψ, 0 = along +X, + = counter-clockwise (left)
  double y_rate_mps = 0.0;      // Ẏ as in eq. (2): the rate of the lateral error
  double yaw_rate_radps = 0.0;  // ω = ψ̇
  double speed_mps = 0.0;       // V_x
  double road_wheel_rad = 0.0;  // δ the tyres see: the command, or lagging it (servo lag)
};

// Below this speed the car has no lateral dynamics (the model divides by V_x; model::validate's
// lower bound): Y and ψ hold, Ẏ = ω = 0. Reverse driving is longitudinal only as well.
inline constexpr double kMinLateralSpeedMps = 0.01;

class SimVehicle {
 public:
  // `car` gives the physical parameters (its speed_mps and sample_time_s are ignored: the
  // vehicle's own speed and the step length are used). Throws std::invalid_argument when the
  // parameters (at a valid speed) or the time constant (>= 0; 0 = the speed jumps to the
  // command) or the effects (servo time constant in [0, 1] s, μ > 0) are invalid.
  SimVehicle(const model::LateralParams& car, model::Discretisation plant,
             double speed_time_constant_s, const PlantEffects& effects = {});

  // Puts the car at a pose with a speed; lateral rates zero, speed command = speed.
  void reset(double x_m, double y_m, double heading_rad, double speed_mps) noexcept;
  void set_state(const VehicleState& state) noexcept { state_ = state; }

  // Advances dt_s > 0 with steering δ (rad, + = left) and the speed command held over the step.
  // Lateral: x ← A(V)·x + B(V)·δ with V the speed at the start of the step (the discrete model
  // for (V, dt) is cached; a new pair recomputes it with fixed-size matrices). No allocation.
  // Longitudinal: X += V·cos ψ·dt (ψ at the start of the step); V follows the command with the
  // exact first-order-lag step V ← V_cmd + (V − V_cmd)·exp(−dt/τ).
  // Effects (PlantEffects, a non-zero disturbance held over the step), with x of eqs. (1)–(2):
  //  - servo lag: the road wheel obeys τ_s·δ̇ = δ_cmd − δ (exact: δ ← δ_cmd + (δ − δ_cmd)·
  //    exp(−dt/τ_s)) and eqs. (1)–(2) are driven by δ, not by the command;
  //  - disturbances: ẋ2 += F_d/m (a side force added to the tyre forces in eq. (1)'s
  //    m·(ÿ + V_x·ψ̇) = F_yf + F_yr) and ẋ4 += ψ̈_d (a yaw moment I_z·ψ̈_d added to
  //    I_z·ψ̈ = l_f·F_yf − l_r·F_yr);
  //  - linear tyres: the exact ZOH step of the augmented system, x⁺ = E·[x, δ, δ_cmd, F_d, ψ̈_d]
  //    with E from exp of its continuous matrix over dt (the Euler plant: x⁺ = A·x + B·δ +
  //    dt·(e2·F_d/m + e4·ψ̈_d), eq. (2) with δ at the start of the step);
  //  - Fiala tyres: ẋ = f(x, δ(t)) with the axle forces 2·fiala_lateral_force(s, C, μ, F_z) of
  //    the slips of eqs. (1)–(2), s_f = δ − (ẏ + l_f·ω)/V_x and s_r = −(ẏ − l_r·ω)/V_x with
  //    ẏ = x2 − V_x·x3 (the same kinematics, only the force law differs), one classical RK4
  //    step of dt with δ(t) exact inside it, whatever the discretisation.
  // Without effects the step is the one above, bit for bit.
  void step(double steering_rad, double commanded_speed_mps, double dt_s,
            const LateralDisturbance& disturbance = {});

  const VehicleState& state() const noexcept { return state_; }
  // Lateral error state about a lane centre line at map Y = centre_y_m, estimation's kModelYLeft
  // convention: x1 = Y − y_c, x2 = Ẏ, x3 = ψ, x4 = ω. RT-safe.
  Eigen::Vector4d lateral_state(double centre_y_m) const noexcept;
  // Mean accelerations over the last step: along the car (V̇) and sideways (Ẍ of x1 = Ẏ's rate,
  // which on a straight road is the inertial lateral acceleration ÿ + V·ψ̇ of the body).
  double longitudinal_accel_mps2() const noexcept { return longitudinal_accel_mps2_; }
  double lateral_accel_mps2() const noexcept { return lateral_accel_mps2_; }

  const model::LateralParams& car() const noexcept { return car_; }
  const PlantEffects& effects() const noexcept { return effects_; }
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
  // The exact ZOH step of the linear plant with the servo state and the disturbances as inputs
  // (vehicle_effects.cpp): x⁺ = E·[x, δ, δ_cmd, F_d, ψ̈_d].
  struct EffectsEntry {
    bool used = false;
    double speed_mps = 0.0;
    double dt_s = 0.0;
    Eigen::Matrix<double, 4, 8> e = Eigen::Matrix<double, 4, 8>::Zero();
  };
  const model::LateralModel& model_for(double speed_mps, double dt_s);
  const EffectsEntry& effects_model_for(double speed_mps, double dt_s);
  // The lateral step with effects (vehicle_effects.cpp): Fiala tyres by RK4, else the exact
  // augmented ZOH step (or Euler with the plant's Euler form).
  void step_with_effects(double command_rad, double wheel0_rad, const LateralDisturbance& d,
                         double speed_mps, double dt_s);
  Eigen::Vector4d rk4_step(const Eigen::Vector4d& x, double command_rad, double wheel0_rad,
                           const LateralDisturbance& d, double speed_mps, double dt_s) const;
  Eigen::Vector4d nonlinear_rate(const Eigen::Vector4d& x, double wheel_rad,
                                 const LateralDisturbance& d, double speed_mps) const noexcept;
  double wheel_at(double command_rad, double wheel0_rad, double t_s) const noexcept;

  model::LateralParams car_;
  model::Discretisation plant_;
  double speed_time_constant_s_;
  VehicleState state_;
  std::array<CacheEntry, 4> cache_{};  // small: a full substep and the odd split steps
  std::size_t next_slot_ = 0;
  PlantEffects effects_;
  bool plain_ = true;  // no servo lag, linear tyres: the road wheel is the command
  double front_load_n_ = 0.0, rear_load_n_ = 0.0;  // static F_z per tyre (Fiala)
  std::array<EffectsEntry, 4> effects_cache_{};
  std::size_t next_effects_slot_ = 0;
  std::uint64_t model_computations_ = 0;
  double longitudinal_accel_mps2_ = 0.0;
  double lateral_accel_mps2_ = 0.0;
};

}  // namespace adpilot::sim
