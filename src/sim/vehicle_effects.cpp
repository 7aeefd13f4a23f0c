// The simulated car's lateral step with effects (vehicle.hpp): servo lag, lateral disturbances
// and Fiala tyres on top of eqs. (1)–(2). Fixed-size Eigen only: no allocation per step.
#include <cmath>

#include "adpilot/math/expm.hpp"
#include "adpilot/sim/vehicle.hpp"

namespace adpilot::sim {
namespace {

using Matrix8d = Eigen::Matrix<double, 8, 8>;

// The augmented continuous system of eqs. (1)–(2) with the servo and the disturbances: state
// [x1..x4, δ] and inputs [δ_cmd, F_d, ψ̈_d] held over the step, as one 8×8 matrix
// [[F, G], [0, 0]]; its exponential over dt holds the exact ZOH step (as zoh_fixed in
// vehicle.cpp). Without a servo lag (τ_s = 0) the command drives eqs. (1)–(2) directly.
Eigen::Matrix<double, 4, 8> augmented_zoh(const model::LateralParams& p, double servo_tau_s,
                                          double dt_s) {
  const model::LateralModel c = model::continuous_lateral_model(p);
  Matrix8d m = Matrix8d::Zero();
  m.topLeftCorner<4, 4>() = c.a;
  if (servo_tau_s > 0.0) {
    m.block<4, 1>(0, 4) = c.b;  // eqs. (1)–(2) driven by the road wheel δ
    m(4, 4) = -1.0 / servo_tau_s;
    m(4, 5) = 1.0 / servo_tau_s;  // τ_s·δ̇ = δ_cmd − δ
  } else {
    m.block<4, 1>(0, 5) = c.b;
  }
  m(1, 6) = 1.0 / p.mass_kg;                // ẋ2 += F_d/m
  m(3, 7) = 1.0;                            // ẋ4 += ψ̈_d
  const Matrix8d e = math::expm(m * dt_s);  // fixed size: no heap allocation
  return e.topRows<4>();
}

}  // namespace

double SimVehicle::wheel_at(double command_rad, double wheel0_rad, double t_s) const noexcept {
  const double tau = effects_.servo_time_constant_s;
  if (!(tau > 0.0)) {
    return command_rad;
  }
  return command_rad + (wheel0_rad - command_rad) * std::exp(-t_s / tau);
}

const SimVehicle::EffectsEntry& SimVehicle::effects_model_for(double speed_mps, double dt_s) {
  for (const EffectsEntry& e : effects_cache_) {
    if (e.used && e.speed_mps == speed_mps && e.dt_s == dt_s) {
      return e;
    }
  }
  EffectsEntry& slot = effects_cache_[next_effects_slot_];
  next_effects_slot_ = (next_effects_slot_ + 1) % effects_cache_.size();
  model::LateralParams p = car_;
  p.speed_mps = speed_mps;
  p.sample_time_s = dt_s;
  slot.e = augmented_zoh(p, effects_.servo_time_constant_s, dt_s);
  slot.speed_mps = speed_mps;
  slot.dt_s = dt_s;
  slot.used = true;
  ++model_computations_;
  return slot;
}

Eigen::Vector4d SimVehicle::nonlinear_rate(const Eigen::Vector4d& x, double wheel_rad,
                                           const LateralDisturbance& d,
                                           double speed_mps) const noexcept {
  const double lf = car_.cg_to_front_m, lr = car_.cg_to_rear_m;
  const double mu = effects_.friction_mu;
  const double body_rate = x(1) - speed_mps * x(2);  // ẏ = ė1 − V_x·e2 on a straight road
  const double slip_f = wheel_rad - (body_rate + lf * x(3)) / speed_mps;
  const double slip_r = -(body_rate - lr * x(3)) / speed_mps;
  // Two tyres per axle, as the 2·C_α of eq. (2).
  const double ff =
      2.0 * fiala_lateral_force(slip_f, car_.cornering_front_n_per_rad, mu, front_load_n_);
  const double fr =
      2.0 * fiala_lateral_force(slip_r, car_.cornering_rear_n_per_rad, mu, rear_load_n_);
  return Eigen::Vector4d(x(1), (ff + fr + d.force_n) / car_.mass_kg, x(3),
                         (lf * ff - lr * fr) / car_.yaw_inertia_kgm2 + d.yaw_accel_radps2);
}

Eigen::Vector4d SimVehicle::rk4_step(const Eigen::Vector4d& x, double command_rad,
                                     double wheel0_rad, const LateralDisturbance& d,
                                     double speed_mps, double dt_s) const {
  const double h = dt_s;
  const double w_mid = wheel_at(command_rad, wheel0_rad, 0.5 * h);
  // δ(0) is the lagged wheel, or the command itself without a lag (wheel_at(·, ·, 0)).
  const Eigen::Vector4d k1 =
      nonlinear_rate(x, wheel_at(command_rad, wheel0_rad, 0.0), d, speed_mps);
  const Eigen::Vector4d k2 = nonlinear_rate(x + 0.5 * h * k1, w_mid, d, speed_mps);
  const Eigen::Vector4d k3 = nonlinear_rate(x + 0.5 * h * k2, w_mid, d, speed_mps);
  const Eigen::Vector4d k4 =
      nonlinear_rate(x + h * k3, wheel_at(command_rad, wheel0_rad, h), d, speed_mps);
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void SimVehicle::step_with_effects(double command_rad, double wheel0_rad,
                                   const LateralDisturbance& d, double speed_mps, double dt_s) {
  const Eigen::Vector4d x(state_.y_m, state_.y_rate_mps, state_.heading_rad, state_.yaw_rate_radps);
  Eigen::Vector4d next;
  if (effects_.tyre == TyreModel::kFiala) {
    next = rk4_step(x, command_rad, wheel0_rad, d, speed_mps, dt_s);
  } else if (plant_ == model::Discretisation::kEuler) {
    const model::LateralModel& m = model_for(speed_mps, dt_s);
    next = m.a * x + m.b * wheel_at(command_rad, wheel0_rad, 0.0);  // eq. (2), δ at the start
    next(1) += dt_s * d.force_n / car_.mass_kg;
    next(3) += dt_s * d.yaw_accel_radps2;
  } else {
    const Eigen::Matrix<double, 4, 8>& e = effects_model_for(speed_mps, dt_s).e;
    Eigen::Matrix<double, 8, 1> z;
    z << x, wheel0_rad, command_rad, d.force_n, d.yaw_accel_radps2;
    next = e * z;
  }
  state_.y_m = next(0);
  state_.y_rate_mps = next(1);
  state_.heading_rad = next(2);
  state_.yaw_rate_radps = next(3);
}

}  // namespace adpilot::sim
