// The least-squares step both data-driven learners share (Algorithms 2 and 4): solve the fixed
// D×p problem A·θ ≈ b with equilibrated columns and a column-pivoted QR, so the conditioning of
// the data is not squared (no normal equations). Fixed-size, no allocation, RT-safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/QR>
#include <cmath>

namespace adpilot::adp::detail {

enum class SolveStatus { kOk, kZeroColumn, kRankDeficient, kNonFinite };

// `a` is scaled in place. rank_tolerance: singular values below tolerance·σ_max count as zero.
template <class Regression, class Rhs, class Unknowns>
SolveStatus equilibrated_solve(Regression& a, const Rhs& b, double rank_tolerance,
                               Unknowns* theta) noexcept {
  Unknowns scale;
  for (int c = 0; c < a.cols(); ++c) {
    const double norm = a.col(c).norm();
    if (!(norm > 0.0) || !std::isfinite(norm)) {
      return SolveStatus::kZeroColumn;
    }
    scale(c) = 1.0 / norm;
    a.col(c) *= scale(c);
  }
  Eigen::ColPivHouseholderQR<Regression> qr(a);
  qr.setThreshold(rank_tolerance);
  if (qr.rank() < a.cols()) {
    return SolveStatus::kRankDeficient;
  }
  *theta = (qr.solve(b)).cwiseProduct(scale);
  return theta->allFinite() ? SolveStatus::kOk : SolveStatus::kNonFinite;
}

}  // namespace adpilot::adp::detail
