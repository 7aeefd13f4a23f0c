// What both data-driven learners (Algorithm 2 on x, Algorithm 4 on z) share besides the
// least-squares step (equilibrated_solve.hpp): the checks of Q, R and the options, the quadratic
// coefficients of the Kronecker features, the row-by-row Givens update of the triangular factor
// of Φ, and the rank condition on Φ's columns. Fixed-size, no allocation, RT-safe (except the
// constructor-time checks, which throw).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "adpilot/adp/state_feedback_learner.hpp"  // LearnerOptions, RankReport
#include "adpilot/math/kronecker.hpp"

namespace adpilot::adp::detail {

// Throws std::invalid_argument unless Q is finite, symmetric and positive semidefinite, R finite,
// symmetric and positive definite, and the options in range (at most `max_iterations` policy
// evaluations: the learner's result arrays). `q_name` names Q in the message.
template <class QMatrix, class RMatrix>
void check_weights(const QMatrix& q, const RMatrix& r, const LearnerOptions& options,
                   int max_iterations, const char* q_name) {
  if (!q.allFinite() || !(q - q.transpose()).isZero(0.0) ||
      q.ldlt().vectorD().minCoeff() < -1e-12 * (1.0 + q.norm())) {
    throw std::invalid_argument(std::string(q_name) +
                                " must be finite, symmetric and positive semidefinite");
  }
  Eigen::LLT<RMatrix> llt(r);
  if (!r.allFinite() || !(r - r.transpose()).isZero(0.0) || llt.info() != Eigen::Success) {
    throw std::invalid_argument("R must be finite, symmetric and positive definite");
  }
  if (!(options.epsilon > 0.0) || !std::isfinite(options.epsilon)) {
    throw std::invalid_argument("epsilon must be finite and > 0");
  }
  if (options.max_iterations < 1 || options.max_iterations > max_iterations) {
    throw std::invalid_argument("max_iterations must be in [1, " + std::to_string(max_iterations) +
                                "]");
  }
  if (!(options.rank_tolerance > 0.0) || !(options.rank_tolerance < 1.0)) {
    throw std::invalid_argument("rank_tolerance must be in (0, 1)");
  }
}

// vecs(½(S + Sᵀ)) for any square S: the coefficients c with vᵀSv = vecv(v)ᵀc.
template <int K>
Eigen::Matrix<double, math::tri(K), 1> quadratic_coefficients(
    const Eigen::Matrix<double, K, K>& s) {
  const Eigen::Matrix<double, K, K> sym = 0.5 * (s + s.transpose());
  return math::vecs<K>(sym);
}

// Appends row φ to Φ by rotating it into Φ's upper-triangular factor R (RᵀR = ΦᵀΦ; Golub & Van
// Loan §5.1.8): the least squares never forms ΦᵀΦ and needs no storage growing with the samples.
template <int F>
void givens_update(Eigen::Matrix<double, F, F>& r_factor,
                   Eigen::Matrix<double, F, 1> phi) noexcept {
  for (int i = 0; i < F; ++i) {
    const double f = phi(i);
    if (f == 0.0) {
      continue;
    }
    const double d = r_factor(i, i);
    const double rho = std::sqrt(d * d + f * f);  // |d|, |f| far from overflow here
    const double c = d / rho;
    const double s = f / rho;
    r_factor(i, i) = rho;
    for (int j = i + 1; j < F; ++j) {
      const double rij = r_factor(i, j);
      r_factor(i, j) = c * rij + s * phi(j);
      phi(j) = -s * rij + c * phi(j);
    }
  }
}

// The rank condition on the unknowns' columns of Φ (eq. (17) for Algorithm 2, eq. (30) for
// Algorithm 4), taken from the same columns of R (same column norms and singular values): rank
// and condition number after equilibrating the columns.
template <class Columns>
RankReport column_rank(Columns cols, double rank_tolerance) noexcept {
  RankReport report;
  report.required = static_cast<int>(cols.cols());
  for (int c = 0; c < cols.cols(); ++c) {
    const double norm = cols.col(c).norm();
    if (norm > 0.0) {
      cols.col(c) /= norm;
    }
  }
// GCC 12 reports a false -Wmaybe-uninitialized inside Eigen's fixed-size JacobiSVD.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  const Eigen::JacobiSVD<Columns> svd(cols);
  // A copy (a fixed-size vector, no allocation): through a reference GCC 12's maybe-uninitialized
  // analysis loses track of the SVD's storage.
  // NOLINTNEXTLINE(performance-unnecessary-copy-initialization)
  const typename Eigen::JacobiSVD<Columns>::SingularValuesType sigma = svd.singularValues();
  const double smax = sigma(0);
  report.rank = 0;
  for (int i = 0; i < sigma.size(); ++i) {
    if (smax > 0.0 && sigma(i) > rank_tolerance * smax) {
      ++report.rank;
    }
  }
  const double smin = sigma(sigma.size() - 1);
  report.condition = smin > 0.0 ? smax / smin : std::numeric_limits<double>::infinity();
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
  return report;
}

}  // namespace adpilot::adp::detail
