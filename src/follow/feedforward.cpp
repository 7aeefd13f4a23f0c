// Phase one of Algorithm 6: least-squares feedforward, eqs. (52)–(61).
#include "adpilot/follow/feedforward.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace adpilot::follow {

FeedforwardRow feedforward_regressor(double speed_mps, double yaw_rate_radps, double slip_rad,
                                     double steering_rad) {
  const FeatureF pf = phi_f(speed_mps, yaw_rate_radps);
  const FeatureG pg = phi_g(speed_mps);
  FeedforwardRow row = FeedforwardRow::Zero();
  // Φ_fᵀ ⊗ I2: column 2k+i carries Φ_f,k in row i.
  for (int k = 0; k < kFeatureF; ++k) {
    row(0, 2 * k) = pf(k);
    row(1, 2 * k + 1) = pf(k);
  }
  // Φ_gᵀ ⊗ [u2, β] ⊗ I2: vect(g_l) = [g11, g21, g12, g22]; g_l·[u2, β] = [u2, β] ⊗ I2 · vect(g_l).
  const double ub[2] = {steering_rad, slip_rad};
  for (int k = 0; k < kFeatureG; ++k) {
    for (int j = 0; j < 2; ++j) {
      const int col = 2 * kFeatureF + 4 * k + 2 * j;
      row(0, col) = pg(k) * ub[j];
      row(1, col + 1) = pg(k) * ub[j];
    }
  }
  return row;
}

Eigen::Vector2d LateralModelEstimate::f(double speed_mps, double yaw_rate_radps) const {
  return wf * phi_f(speed_mps, yaw_rate_radps);
}

Eigen::Matrix2d LateralModelEstimate::g(double speed_mps) const {
  const Eigen::Vector4d v = wg * phi_g(speed_mps);
  Eigen::Matrix2d g;
  g << v(0), v(2), v(1), v(3);  // vect is column-major
  return g;
}

bool LateralModelEstimate::feedforward(double leader_speed_mps, double leader_yaw_rate_radps,
                                       double* steering_rad, double* slip_rad) const {
  if (!std::isfinite(leader_yaw_rate_radps)) {
    return false;
  }
  const double v = guarded_speed(leader_speed_mps);
  const Eigen::Matrix2d gm = g(v);
  const Eigen::Vector2d fv = f(v, leader_yaw_rate_radps);
  const double det = gm.determinant();
  const double scale = std::abs(gm(0, 0) * gm(1, 1)) + std::abs(gm(0, 1) * gm(1, 0));
  if (!std::isfinite(det) || !(std::abs(det) > 1e-12 * scale)) {
    return false;
  }
  const Eigen::Vector2d x = -gm.inverse() * fv;  // (61)
  if (!x.allFinite()) {
    return false;
  }
  *steering_rad = x(0);
  *slip_rad = x(1);
  return true;
}

LateralModelEstimate LateralModelEstimate::from_coefficients(const model::ReducedCoefficients& c) {
  LateralModelEstimate m;
  m.wf << c.lambda1, 0.0, 0.0, 0.0, -1.0, c.theta1;
  m.wg << c.lambda3, 0.0, 0.0, c.theta3, c.lambda2, 0.0, 0.0, c.theta2;
  return m;
}

FeedforwardLearner::FeedforwardLearner(int max_intervals) {
  if (max_intervals < 1) {
    throw std::invalid_argument("FeedforwardLearner needs max_intervals >= 1");
  }
  lambda_.resize(2 * max_intervals, kFeedforwardUnknowns);
  xi_.resize(2 * max_intervals);
}

bool FeedforwardLearner::add_interval(const Eigen::Vector2d& delta,
                                      const FeedforwardRow& integral) {
  if (2 * (count_ + 1) > lambda_.rows() || !delta.allFinite() || !integral.allFinite()) {
    return false;
  }
  lambda_.block<2, kFeedforwardUnknowns>(2 * count_, 0) = integral;
  xi_.segment<2>(2 * count_) = delta;
  ++count_;
  return true;
}

FeedforwardFit FeedforwardLearner::solve(double relative_threshold) const {
  FeedforwardFit fit;
  fit.intervals = count_;
  if (2 * count_ < kFeedforwardUnknowns) {
    fit.message =
        "phase one needs at least 7 intervals (14 unknowns), got " + std::to_string(count_);
    return fit;
  }
  const Eigen::MatrixXd a = lambda_.topRows(2 * count_);
  const Eigen::VectorXd b = xi_.head(2 * count_);
  // Column equilibration: the columns differ by orders of magnitude (ω/v² against ω).
  Eigen::VectorXd scale = a.colwise().norm().transpose();
  for (int j = 0; j < scale.size(); ++j) {
    scale(j) = scale(j) > 0.0 ? 1.0 / scale(j) : 1.0;
  }
  const Eigen::MatrixXd as = a * scale.asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(as, Eigen::ComputeThinU | Eigen::ComputeThinV);
  svd.setThreshold(relative_threshold);
  fit.rank = static_cast<int>(svd.rank());
  const auto& sv = svd.singularValues();
  fit.condition =
      sv(sv.size() - 1) > 0.0 ? sv(0) / sv(sv.size() - 1) : std::numeric_limits<double>::infinity();
  const Eigen::VectorXd x = scale.asDiagonal() * svd.solve(b);
  if (!x.allFinite()) {
    fit.message = "phase-one least squares produced non-finite weights";
    return fit;
  }
  fit.residual_rms = std::sqrt((a * x - b).squaredNorm() / static_cast<double>(b.size()));
  for (int k = 0; k < kFeatureF; ++k) {
    fit.model.wf.col(k) = x.segment<2>(2 * k);
  }
  for (int k = 0; k < kFeatureG; ++k) {
    fit.model.wg.col(k) = x.segment<4>(2 * kFeatureF + 4 * k);
  }
  fit.ok = true;
  return fit;
}

}  // namespace adpilot::follow
