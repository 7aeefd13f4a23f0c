// A stabilising initial gain K0 with margin, from the kinematic bicycle model alone (it needs
// only the wheelbase l_f + l_r and the speed, no tyre data): Algorithm 2 needs a stabilising K0,
// and the report's Table 2 K0 has ρ(A − BK0) = 0.99994 on this car — a lateral loop so slow that
// a small model error makes it unstable.
//
// Kinematic lateral error model at speed v (small angles, no side slip): ẋ1 = v·x3,
// ẋ3 = (v / L)·δ — the limit of eqs. (1)–(2) where x2 = v·x3 and the yaw rate x4 = v·δ / L
// follows the steering at once. Its exact ZOH discretisation at t_s, with s = (x1, x3):
//   A = [[1, v·t_s], [0, 1]],  B = [v²·t_s² / (2L), v·t_s / L]ᵀ.
// K_kin is the LQR gain of that model for the cost of eq. (7) restricted to (x1, x3) (weights
// q1, q3 of control.q_diag and R), and K0 = [k1, 0, k3, 0] on the full state of eqs. (1)–(2).
// Setup/offline: allocates, throws std::invalid_argument for a non-positive wheelbase, speed,
// sample time or R, or when the Riccati iteration does not settle.
#pragma once

#include <Eigen/Core>

namespace adpilot::adp {

struct KinematicModel {
  Eigen::Matrix2d a;
  Eigen::Vector2d b;
};
KinematicModel kinematic_lateral_model(double wheelbase_m, double speed_mps, double sample_time_s);

// The report's initial stabilising gain (Table 2), for comparison.
inline Eigen::RowVector4d report_table2_k0() {
  return Eigen::RowVector4d(0.0047, -0.0447, 2.0002, 0.0002);
}

// The gain on (x1, x3) and the 4-entry K0 it gives.
Eigen::RowVector2d kinematic_lqr_gain(const KinematicModel& m, double q1, double q3, double r);
Eigen::RowVector4d kinematic_initial_gain(double wheelbase_m, double speed_mps,
                                          double sample_time_s, double q1, double q3, double r);

}  // namespace adpilot::adp
