// K0 with margin from the kinematic bicycle model (adp/initial_gain.hpp).
#include "adpilot/adp/initial_gain.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <stdexcept>

namespace adpilot::adp {

KinematicModel kinematic_lateral_model(double wheelbase_m, double speed_mps, double sample_time_s) {
  if (!(wheelbase_m > 0.0) || !(speed_mps > 0.0) || !(sample_time_s > 0.0) ||
      !std::isfinite(wheelbase_m * speed_mps * sample_time_s)) {
    throw std::invalid_argument(
        "kinematic K0: the wheelbase, the speed and the sample time must be finite and > 0");
  }
  const double v = speed_mps, t = sample_time_s, l = wheelbase_m;
  KinematicModel m;
  m.a << 1.0, v * t, 0.0, 1.0;
  m.b << v * v * t * t / (2.0 * l), v * t / l;
  return m;
}

Eigen::RowVector2d kinematic_lqr_gain(const KinematicModel& m, double q1, double q3, double r) {
  if (!(r > 0.0) || !(q1 > 0.0) || !(q3 >= 0.0) || !std::isfinite(q1 + q3 + r)) {
    throw std::invalid_argument("kinematic K0: needs q1 > 0, q3 >= 0 and R > 0 (finite)");
  }
  // The Riccati difference equation iterated from P = Q (value iteration) until it settles:
  // (A, B) is controllable and (A, Q^½) observable with q1 > 0, so it converges to the
  // stabilising solution of the DARE, eq. (8) on this model.
  const Eigen::Matrix2d q = Eigen::Vector2d(q1, q3).asDiagonal();
  Eigen::Matrix2d p = q;
  for (int i = 0; i < 1000000; ++i) {
    const double s = r + m.b.dot(p * m.b);
    const Eigen::RowVector2d k = (m.b.transpose() * p * m.a) / s;
    Eigen::Matrix2d next = q + m.a.transpose() * p * (m.a - m.b * k);
    next = 0.5 * (next + next.transpose());
    const bool settled = (next - p).norm() <= 1e-13 * next.norm();
    p = next;
    if (settled) {
      return (m.b.transpose() * p * m.a) / (r + m.b.dot(p * m.b));
    }
  }
  throw std::invalid_argument("kinematic K0: the Riccati iteration did not settle");
}

Eigen::RowVector4d kinematic_initial_gain(double wheelbase_m, double speed_mps,
                                          double sample_time_s, double q1, double q3, double r) {
  const Eigen::RowVector2d k =
      kinematic_lqr_gain(kinematic_lateral_model(wheelbase_m, speed_mps, sample_time_s), q1, q3, r);
  return Eigen::RowVector4d(k(0), 0.0, k(1), 0.0);
}

}  // namespace adpilot::adp
