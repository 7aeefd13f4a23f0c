// K* of a car's nominal ZOH model at a speed, by Algorithm 1 (Hewer's policy iteration from K0):
// the model-based truth the learning tests compare against. One definition for the test files.
#pragma once

#include <Eigen/Core>

#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::test {

inline Eigen::RowVector4d model_k_star(model::LateralParams car, double speed_mps,
                                       const Eigen::Vector4d& q_diag, double r,
                                       const Eigen::RowVector4d& k0) {
  car.speed_mps = speed_mps;
  const model::LateralModel m = model::zoh_lateral_model(car);
  Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
  q.diagonal() = q_diag;
  Eigen::MatrixXd rr(1, 1);
  rr(0, 0) = r;
  math::PolicyIterationOptions pio;
  pio.max_iterations = 200;
  return math::policy_iteration(m.a, m.b, q, rr, k0, pio).k;
}

}  // namespace adpilot::test
