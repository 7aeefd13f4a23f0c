// The best static gain on part of the state (math/partial_state_gain.hpp).
#include "adpilot/math/partial_state_gain.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

#include "adpilot/math/lqr.hpp"

namespace adpilot::math {

double partial_state_cost(const Eigen::MatrixXd& f, const Eigen::MatrixXd& g,
                          const Eigen::MatrixXd& q, double r, const Eigen::RowVectorXd& k) {
  const Eigen::Index n = f.rows();
  const Eigen::Index m = k.size();
  Eigen::RowVectorXd kz = Eigen::RowVectorXd::Zero(n);
  kz.head(m) = k;
  const Eigen::MatrixXd closed = f - g * kz;
  if (!k.allFinite() || !is_schur(closed)) {
    return std::numeric_limits<double>::infinity();
  }
  Eigen::MatrixXd qz = Eigen::MatrixXd::Zero(n, n);
  qz.topLeftCorner(m, m) = q;
  qz += kz.transpose() * r * kz;
  const Eigen::MatrixXd p = solve_discrete_lyapunov(closed, qz);
  return p.topLeftCorner(m, m).trace();
}

PartialStateGain best_partial_state_gain(const Eigen::MatrixXd& f, const Eigen::MatrixXd& g,
                                         const Eigen::MatrixXd& q, double r,
                                         const Eigen::RowVectorXd& k_start, int max_iterations) {
  const Eigen::Index m = k_start.size();
  const auto cost = [&](const Eigen::RowVectorXd& k) { return partial_state_cost(f, g, q, r, k); };
  PartialStateGain out;
  out.k = k_start;
  out.cost = cost(out.k);
  if (!std::isfinite(out.cost)) {
    return out;
  }
  constexpr double kH = 1e-4;  // central-difference step per entry
  const auto unit = [m](Eigen::Index i) {
    Eigen::RowVectorXd e = Eigen::RowVectorXd::Zero(m);
    e(i) = kH;
    return e;
  };
  for (; out.iterations < max_iterations; ++out.iterations) {
    const Eigen::RowVectorXd& k = out.k;
    Eigen::VectorXd grad(m);
    Eigen::MatrixXd hess(m, m);
    for (Eigen::Index a = 0; a < m; ++a) {
      const Eigen::RowVectorXd ea = unit(a);
      grad(a) = (cost(k + ea) - cost(k - ea)) / (2 * kH);
      for (Eigen::Index b = a; b < m; ++b) {
        const Eigen::RowVectorXd eb = unit(b);
        hess(a, b) = hess(b, a) =
            (cost(k + ea + eb) - cost(k + ea - eb) - cost(k - ea + eb) + cost(k - ea - eb)) /
            (4 * kH * kH);
      }
    }
    const Eigen::LLT<Eigen::MatrixXd> llt(hess);
    Eigen::RowVectorXd step = llt.info() == Eigen::Success
                                  ? Eigen::RowVectorXd(llt.solve(grad).transpose())
                                  : Eigen::RowVectorXd(1e-3 * grad.transpose());
    // Backtracking: a step that does not lower J is halved.
    double jn = cost(k - step);
    for (int halvings = 0; !(jn < out.cost) && halvings < 30; ++halvings) {
      step *= 0.5;
      jn = cost(k - step);
    }
    if (!(jn < out.cost)) {
      out.converged = true;  // no lower point along the step: a minimum to the differences'
      break;                 // resolution
    }
    out.k -= step;
    out.cost = jn;
    if (step.norm() < 1e-10 * out.k.norm()) {
      ++out.iterations;
      out.converged = true;
      break;
    }
  }
  return out;
}

}  // namespace adpilot::math
