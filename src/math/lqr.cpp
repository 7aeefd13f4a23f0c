// Model-based LQ tools: Lyapunov solve, Hewer policy iteration (Algorithms 1 and 3), DARE residual.
#include "adpilot/math/lqr.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace adpilot::math {
namespace {

void require(bool condition, const std::string& message) {
  if (!condition) {
    throw std::invalid_argument(message);
  }
}

std::string shape(const Eigen::MatrixXd& m) {
  std::ostringstream s;
  s << m.rows() << "x" << m.cols();
  return s.str();
}

void check_lq_shapes(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                     const Eigen::MatrixXd& r) {
  const auto n = a.rows();
  require(a.cols() == n, "A must be square, got " + shape(a));
  require(b.rows() == n, "B must have " + std::to_string(n) + " rows, got " + shape(b));
  require(q.rows() == n && q.cols() == n, "Q must be " + shape(a) + ", got " + shape(q));
  require(r.rows() == b.cols() && r.cols() == b.cols(),
          "R must be square with the column count of B, got " + shape(r));
  require(q.isApprox(q.transpose(), 1e-12) || (q - q.transpose()).norm() == 0.0,
          "Q must be symmetric");
  Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (r + r.transpose()));
  require(llt.info() == Eigen::Success, "R must be symmetric positive definite");
}

}  // namespace

double spectral_radius(const Eigen::MatrixXd& a) {
  require(a.rows() == a.cols(), "spectral_radius needs a square matrix, got " + shape(a));
  if (a.size() == 0) {
    return 0.0;
  }
  Eigen::EigenSolver<Eigen::MatrixXd> solver(a, /*computeEigenvectors=*/false);
  return solver.eigenvalues().cwiseAbs().maxCoeff();
}

bool is_schur(const Eigen::MatrixXd& a, double margin) {
  return spectral_radius(a) < 1.0 - margin;
}

Eigen::MatrixXd solve_discrete_lyapunov(const Eigen::MatrixXd& a, const Eigen::MatrixXd& q) {
  const auto n = a.rows();
  require(a.cols() == n, "Lyapunov: A must be square, got " + shape(a));
  require(q.rows() == n && q.cols() == n, "Lyapunov: Q must match A, got " + shape(q));
  // vec(AᵀXA) = (Aᵀ ⊗ Aᵀ) vec(X).
  const Eigen::MatrixXd at = a.transpose();
  Eigen::MatrixXd kron(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      kron.block(i * n, j * n, n, n) = at(i, j) * at;
    }
  }
  const Eigen::MatrixXd lhs = Eigen::MatrixXd::Identity(n * n, n * n) - kron;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(lhs);
  // Singular exactly when λᵢ(A)λⱼ(A) = 1 for some pair: no unique solution.
  require(lu.rank() == n * n, "Lyapunov: no unique solution (A has eigenvalues with λᵢλⱼ = 1)");
  const Eigen::VectorXd qv = Eigen::Map<const Eigen::VectorXd>(q.data(), n * n);
  const Eigen::VectorXd xv = lu.solve(qv);
  const Eigen::MatrixXd x = Eigen::Map<const Eigen::MatrixXd>(xv.data(), n, n);
  return 0.5 * (x + x.transpose());
}

Eigen::MatrixXd lqr_gain(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                         const Eigen::MatrixXd& r, const Eigen::MatrixXd& p) {
  const Eigen::MatrixXd h = r + b.transpose() * p * b;
  return h.ldlt().solve(b.transpose() * p * a);
}

double dare_residual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                     const Eigen::MatrixXd& r, const Eigen::MatrixXd& p) {
  check_lq_shapes(a, b, q, r);
  const Eigen::MatrixXd bpa = b.transpose() * p * a;
  const Eigen::MatrixXd h = r + b.transpose() * p * b;
  const Eigen::MatrixXd res = a.transpose() * p * a - p + q - bpa.transpose() * h.ldlt().solve(bpa);
  return res.norm();
}

PolicyIterationResult policy_iteration(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                       const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                                       const Eigen::MatrixXd& k0,
                                       const PolicyIterationOptions& options) {
  check_lq_shapes(a, b, q, r);
  require(k0.rows() == b.cols() && k0.cols() == a.rows(), "K0 must be " + std::to_string(b.cols()) +
                                                              "x" + std::to_string(a.rows()) +
                                                              ", got " + shape(k0));
  require(options.epsilon > 0.0 && options.max_iterations > 0,
          "policy iteration needs epsilon > 0 and max_iterations > 0");
  require(is_schur(a - b * k0), "K0 is not stabilising: rho(A - B K0) = " +
                                    std::to_string(spectral_radius(a - b * k0)) + " >= 1");

  PolicyIterationResult result;
  Eigen::MatrixXd k = k0;
  result.k_history.push_back(k);
  Eigen::MatrixXd p_previous;
  for (int j = 0; j < options.max_iterations; ++j) {
    const Eigen::MatrixXd aj = a - b * k;                       // A_j = A − BK_j
    const Eigen::MatrixXd qj = q + k.transpose() * r * k;       // Q + K_jᵀRK_j
    const Eigen::MatrixXd p = solve_discrete_lyapunov(aj, qj);  // eq. (10)
    k = lqr_gain(a, b, r, p);                                   // eq. (11)
    result.k_history.push_back(k);
    result.p = p;
    result.k = k;
    result.iterations = j + 1;
    if (j > 0) {
      const double dp = (p - p_previous).norm();
      result.delta_p.push_back(dp);
      if (dp < options.epsilon) {
        result.converged = true;
        break;
      }
    }
    p_previous = p;
  }
  return result;
}

PolicyIterationResult policy_iteration_output(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                              const Eigen::MatrixXd& c, const Eigen::MatrixXd& q_y,
                                              const Eigen::MatrixXd& r, const Eigen::MatrixXd& k0,
                                              const PolicyIterationOptions& options) {
  require(c.cols() == a.rows(),
          "C must have " + std::to_string(a.rows()) + " columns, got " + shape(c));
  require(q_y.rows() == c.rows() && q_y.cols() == c.rows(),
          "Q_y must be square with the row count of C, got " + shape(q_y));
  return policy_iteration(a, b, c.transpose() * q_y * c, r, k0, options);
}

}  // namespace adpilot::math
