// The simulated car: cached exact (or Euler) lateral model, kinematic X, lagged speed.
#include "adpilot/sim/vehicle.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "adpilot/math/expm.hpp"

namespace adpilot::sim {
namespace {

using Matrix5d = Eigen::Matrix<double, 5, 5>;

// Exact ZOH discretisation as model::zoh_lateral_model: exp([[Ac, Bc], [0, 0]]·t_s).
model::LateralModel zoh_fixed(const model::LateralParams& p) {
  const model::LateralModel c = model::continuous_lateral_model(p);
  Matrix5d aug = Matrix5d::Zero();
  aug.topLeftCorner<4, 4>() = c.a;
  aug.topRightCorner<4, 1>() = c.b;
  const Matrix5d e = math::expm(aug * p.sample_time_s);  // fixed size: no heap allocation
  model::LateralModel d;
  d.a = e.topLeftCorner<4, 4>();
  d.b = e.topRightCorner<4, 1>();
  return d;
}

}  // namespace

SimVehicle::SimVehicle(const model::LateralParams& car, model::Discretisation plant,
                       double speed_time_constant_s, const PlantEffects& effects)
    : car_(car),
      plant_(plant),
      speed_time_constant_s_(speed_time_constant_s),
      effects_(effects),
      plain_(effects.servo_time_constant_s == 0.0 && effects.tyre == TyreModel::kLinear),
      front_load_n_(front_tyre_load_n(car.mass_kg, car.cg_to_front_m, car.cg_to_rear_m)),
      rear_load_n_(rear_tyre_load_n(car.mass_kg, car.cg_to_front_m, car.cg_to_rear_m)) {
  model::LateralParams check = car;
  check.speed_mps = 1.0;  // validate the physical parameters at a legal speed and step
  check.sample_time_s = 0.01;
  if (const std::string e = model::validate(check); !e.empty()) {
    throw std::invalid_argument("sim vehicle: " + e);
  }
  if (!(speed_time_constant_s >= 0.0) || !std::isfinite(speed_time_constant_s)) {
    throw std::invalid_argument("sim vehicle: speed_time_constant_s must be >= 0");
  }
  if (!(effects.servo_time_constant_s >= 0.0 && effects.servo_time_constant_s <= 1.0)) {
    throw std::invalid_argument("sim vehicle: servo_time_constant_s must be in [0, 1]");
  }
  if (!(effects.friction_mu > 0.0 && effects.friction_mu <= 2.0)) {
    throw std::invalid_argument("sim vehicle: tyre_friction_mu must be in (0, 2]");
  }
}

void SimVehicle::reset(double x_m, double y_m, double heading_rad, double speed_mps) noexcept {
  state_ = VehicleState{};
  state_.x_m = x_m;
  state_.y_m = y_m;
  state_.heading_rad = heading_rad;
  state_.speed_mps = speed_mps;
  longitudinal_accel_mps2_ = 0.0;
  lateral_accel_mps2_ = 0.0;
}

const model::LateralModel& SimVehicle::model_for(double speed_mps, double dt_s) {
  for (const CacheEntry& e : cache_) {
    if (e.used && e.speed_mps == speed_mps && e.dt_s == dt_s) {
      return e.model;
    }
  }
  CacheEntry& slot = cache_[next_slot_];
  next_slot_ = (next_slot_ + 1) % cache_.size();
  model::LateralParams p = car_;
  p.speed_mps = speed_mps;
  p.sample_time_s = dt_s;
  slot.model =
      plant_ == model::Discretisation::kEuler ? model::euler_lateral_model(p) : zoh_fixed(p);
  slot.speed_mps = speed_mps;
  slot.dt_s = dt_s;
  slot.used = true;
  ++model_computations_;
  return slot.model;
}

void SimVehicle::step(double steering_rad, double commanded_speed_mps, double dt_s,
                      const LateralDisturbance& disturbance) {
  if (!(dt_s > 0.0)) {
    return;
  }
  const double v = state_.speed_mps;
  const double psi0 = state_.heading_rad;
  const double y_rate0 = state_.y_rate_mps;
  const double wheel0 = plain_ ? steering_rad : state_.road_wheel_rad;
  const bool disturbed = disturbance.force_n != 0.0 || disturbance.yaw_accel_radps2 != 0.0;
  if (v >= kMinLateralSpeedMps && (!plain_ || disturbed)) {
    step_with_effects(steering_rad, wheel0, disturbance, v, dt_s);
  } else if (v >= kMinLateralSpeedMps) {
    const model::LateralModel& m = model_for(v, dt_s);
    Eigen::Vector4d x(state_.y_m, state_.y_rate_mps, state_.heading_rad, state_.yaw_rate_radps);
    const Eigen::Vector4d next = m.a * x + m.b * steering_rad;  // eq. (2) / its exact ZOH form
    state_.y_m = next(0);
    state_.y_rate_mps = next(1);
    state_.heading_rad = next(2);
    state_.yaw_rate_radps = next(3);
  } else {
    state_.y_rate_mps = 0.0;
    state_.yaw_rate_radps = 0.0;
  }
  state_.road_wheel_rad = wheel_at(steering_rad, wheel0, dt_s);
  state_.x_m += v * std::cos(psi0) * dt_s;
  // Exact step of τ·V̇ = V_cmd − V over dt with the command held.
  const double decay =
      speed_time_constant_s_ > 0.0 ? std::exp(-dt_s / speed_time_constant_s_) : 0.0;  // 0: no lag
  double v_next = commanded_speed_mps + (v - commanded_speed_mps) * decay;
  if (std::abs(v_next - commanded_speed_mps) < 1e-9) {
    v_next = commanded_speed_mps;  // settle exactly: a constant speed keeps the model cached
  }
  state_.speed_mps = v_next;
  longitudinal_accel_mps2_ = (v_next - v) / dt_s;
  lateral_accel_mps2_ = (state_.y_rate_mps - y_rate0) / dt_s;
}

Eigen::Vector4d SimVehicle::lateral_state(double centre_y_m) const noexcept {
  return Eigen::Vector4d(state_.y_m - centre_y_m, state_.y_rate_mps, state_.heading_rad,
                         state_.yaw_rate_radps);
}

}  // namespace adpilot::sim
