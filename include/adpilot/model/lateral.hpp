// The lateral error model of the report's eqs. (1)–(2) (Rajamani's bicycle model in error
// coordinates about a straight lane's centre line): state x = [x1, x2, x3, x4] =
// [lateral error (m), its rate (m/s), heading error (rad), its rate (rad/s)], input u = front
// steering angle δ (rad). Discretised either in the report's forward-Euler form or exactly with a
// zero-order hold on u.
#pragma once

#include <Eigen/Core>
#include <string>

namespace adpilot::model {

// Physical parameters of the car (SI units). Cornering stiffnesses are per tyre, as in eq. (2)
// where the axle contributes 2·C_α.
struct LateralParams {
  double mass_kg = 0.0;
  double yaw_inertia_kgm2 = 0.0;           // I_z
  double cornering_front_n_per_rad = 0.0;  // C_αf
  double cornering_rear_n_per_rad = 0.0;   // C_αr
  double cg_to_front_m = 0.0;              // l_f
  double cg_to_rear_m = 0.0;               // l_r
  double speed_mps = 0.0;                  // V_x (> 0: the model divides by it)
  double sample_time_s = 0.0;              // t_s
};

enum class Discretisation { kEuler, kZeroOrderHold };

// Parses "euler" / "zoh"; returns false for anything else.
bool parse_discretisation(const std::string& text, Discretisation* out);
const char* to_string(Discretisation d);

struct LateralModel {
  Eigen::Matrix4d a;
  Eigen::Vector4d b;
};

// Empty string when every parameter is finite and in range, else a message naming the first
// offending field and its allowed range.
std::string validate(const LateralParams& p);

// Continuous-time matrices (Ac, Bc) such that ẋ = Ac·x + Bc·u; eq. (2) is I + Ac·t_s, Bc·t_s.
LateralModel continuous_lateral_model(const LateralParams& p);

// Eq. (2) as printed: A = I + Ac·t_s, B = Bc·t_s. Accurate only when t_s is small against the
// fastest mode (≈ 2(C_αf + C_αr)/(m·V_x)); at scaled-car speeds it can be unstable.
LateralModel euler_lateral_model(const LateralParams& p);

// Exact zero-order-hold discretisation: exp([[Ac, Bc], [0, 0]]·t_s) = [[A, B], [0, 1]].
// Ac is singular (two integrators), so the shortcut B = Ac⁻¹(A − I)Bc is not available.
LateralModel zoh_lateral_model(const LateralParams& p);

LateralModel discrete_lateral_model(const LateralParams& p, Discretisation d);

// Eqs. (1)–(2) behind a first-order steering servo: the road wheel δ follows the commanded
// angle u as τ·δ̇ = u − δ, and δ is what eq. (1) is driven by. State z = [x1, x2, x3, x4, δ]:
//   ż = [[Ac, Bc], [0, −1/τ]]·z + [0; 1/τ]·u.
// τ > 0 (the ÷τ); as τ → 0 it tends to eqs. (1)–(2) with δ = u.
struct ServoLateralModel {
  Eigen::Matrix<double, 5, 5> a;
  Eigen::Matrix<double, 5, 1> b;
};

ServoLateralModel continuous_servo_lateral_model(const LateralParams& p, double tau_s);
// Exact ZOH of u at p.sample_time_s: exp([[A5, B5], [0, 0]]·t_s) = [[F, G], [0, 1]].
ServoLateralModel zoh_servo_lateral_model(const LateralParams& p, double tau_s);

}  // namespace adpilot::model
