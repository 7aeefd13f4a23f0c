// Lateral error model, eqs. (1)–(2), and its exact zero-order-hold discretisation.
#include "adpilot/model/lateral.hpp"

#include <cmath>
#include <sstream>

#include "adpilot/math/expm.hpp"

namespace adpilot::model {

bool parse_discretisation(const std::string& text, Discretisation* out) {
  if (text == "euler") {
    *out = Discretisation::kEuler;
    return true;
  }
  if (text == "zoh") {
    *out = Discretisation::kZeroOrderHold;
    return true;
  }
  return false;
}

const char* to_string(Discretisation d) {
  return d == Discretisation::kEuler ? "euler" : "zoh";
}

std::string validate(const LateralParams& p) {
  struct Field {
    const char* name;
    double value;
    double lo;
    double hi;
  };
  // Ranges: broad physical limits for anything from a 1:10 RC car to a passenger car.
  const Field fields[] = {
      {"mass_kg", p.mass_kg, 0.05, 5000.0},
      {"yaw_inertia_kgm2", p.yaw_inertia_kgm2, 1e-5, 1e4},
      {"cornering_front_n_per_rad", p.cornering_front_n_per_rad, 1e-3, 1e6},
      {"cornering_rear_n_per_rad", p.cornering_rear_n_per_rad, 1e-3, 1e6},
      {"cg_to_front_m", p.cg_to_front_m, 1e-3, 10.0},
      {"cg_to_rear_m", p.cg_to_rear_m, 1e-3, 10.0},
      {"speed_mps", p.speed_mps, 0.01, 100.0},
      {"sample_time_s", p.sample_time_s, 1e-4, 1.0},
  };
  for (const Field& f : fields) {
    if (!std::isfinite(f.value) || f.value < f.lo || f.value > f.hi) {
      std::ostringstream s;
      s << f.name << " = " << f.value << " is outside [" << f.lo << ", " << f.hi << "]";
      return s.str();
    }
  }
  return {};
}

LateralModel continuous_lateral_model(const LateralParams& p) {
  const double cf = p.cornering_front_n_per_rad;
  const double cr = p.cornering_rear_n_per_rad;
  const double m = p.mass_kg;
  const double iz = p.yaw_inertia_kgm2;
  const double lf = p.cg_to_front_m;
  const double lr = p.cg_to_rear_m;
  const double vx = p.speed_mps;
  LateralModel c;
  c.a.setZero();
  c.a(0, 1) = 1.0;
  c.a(1, 1) = -(2 * cf + 2 * cr) / (m * vx);
  c.a(1, 2) = (2 * cf + 2 * cr) / m;
  c.a(1, 3) = (-2 * cf * lf + 2 * cr * lr) / (m * vx);
  c.a(2, 3) = 1.0;
  c.a(3, 1) = -(2 * cf * lf - 2 * cr * lr) / (iz * vx);
  c.a(3, 2) = (2 * cf * lf - 2 * cr * lr) / iz;
  c.a(3, 3) = -(2 * cf * lf * lf + 2 * cr * lr * lr) / (iz * vx);
  c.b << 0.0, 2 * cf / m, 0.0, 2 * cf * lf / iz;
  return c;
}

LateralModel euler_lateral_model(const LateralParams& p) {
  const LateralModel c = continuous_lateral_model(p);
  LateralModel d;
  d.a = Eigen::Matrix4d::Identity() + c.a * p.sample_time_s;
  d.b = c.b * p.sample_time_s;
  return d;
}

LateralModel zoh_lateral_model(const LateralParams& p) {
  const LateralModel c = continuous_lateral_model(p);
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(5, 5);
  aug.topLeftCorner(4, 4) = c.a;
  aug.topRightCorner(4, 1) = c.b;
  const Eigen::MatrixXd e = math::expm(aug * p.sample_time_s);
  LateralModel d;
  d.a = e.topLeftCorner(4, 4);
  d.b = e.topRightCorner(4, 1);
  return d;
}

ServoLateralModel continuous_servo_lateral_model(const LateralParams& p, double tau_s) {
  const LateralModel c = continuous_lateral_model(p);
  ServoLateralModel m;
  m.a.setZero();
  m.a.topLeftCorner<4, 4>() = c.a;
  m.a.topRightCorner<4, 1>() = c.b;
  m.a(4, 4) = -1.0 / tau_s;
  m.b.setZero();
  m.b(4) = 1.0 / tau_s;
  return m;
}

ServoLateralModel zoh_servo_lateral_model(const LateralParams& p, double tau_s) {
  const ServoLateralModel c = continuous_servo_lateral_model(p, tau_s);
  Eigen::Matrix<double, 6, 6> aug = Eigen::Matrix<double, 6, 6>::Zero();
  aug.topLeftCorner<5, 5>() = c.a;
  aug.topRightCorner<5, 1>() = c.b;
  const Eigen::Matrix<double, 6, 6> e =
      math::expm(Eigen::Matrix<double, 6, 6>(aug * p.sample_time_s));
  ServoLateralModel d;
  d.a = e.topLeftCorner<5, 5>();
  d.b = e.topRightCorner<5, 1>();
  return d;
}

LateralModel discrete_lateral_model(const LateralParams& p, Discretisation d) {
  return d == Discretisation::kEuler ? euler_lateral_model(p) : zoh_lateral_model(p);
}

}  // namespace adpilot::model
