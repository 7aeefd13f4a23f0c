// Kalman filter for eqs. (1)–(2)'s lateral state on an identified model (lateral_observer.hpp).
#include "adpilot/estimation/lateral_observer.hpp"

#include <Eigen/Cholesky>
#include <cmath>

namespace adpilot::estimation {

void LateralObserver::initialise(const Eigen::Vector4d& x, const Eigen::Matrix4d& p) noexcept {
  x_ = x;
  p_ = 0.5 * (p + p.transpose());
  p_(1, 1) += config_.x2_initial_std_mps * config_.x2_initial_std_mps;
  initialised_ = true;
}

void LateralObserver::predict(const Eigen::Matrix4d& a, const Eigen::Vector4d& b,
                              double u_rad) noexcept {
  x_ = a * x_ + b * u_rad;
  p_ = a * p_ * a.transpose();
  p_(1, 1) += config_.x2_process_std_mps * config_.x2_process_std_mps;
  p_(3, 3) += config_.x4_process_std_radps * config_.x4_process_std_radps;
}

bool LateralObserver::update(const Eigen::Vector4d& measured,
                             const Eigen::Matrix4d& covariance) noexcept {
  constexpr int kRows[3] = {0, 2, 3};  // x1, x3, x4: measured; x2 is not
  const double floors[3] = {config_.x1_min_std_m, config_.x3_min_std_rad, config_.x4_min_std_radps};
  Eigen::Matrix<double, 3, 4> h = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Vector3d z;
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    h(i, kRows[i]) = 1.0;
    z(i) = measured(kRows[i]);
    for (int j = 0; j < 3; ++j) {
      r(i, j) = covariance(kRows[i], kRows[j]);
    }
    r(i, i) = std::fmax(r(i, i), floors[i] * floors[i]);
  }
  const Eigen::Matrix3d s = h * p_ * h.transpose() + r;
  const Eigen::LLT<Eigen::Matrix3d> llt(s);
  if (llt.info() != Eigen::Success) {
    return false;
  }
  // K = P Hᵀ S⁻¹; Joseph form keeps P symmetric and positive semi-definite.
  const Eigen::Matrix<double, 4, 3> k = llt.solve(h * p_).transpose();
  const Eigen::Vector4d x = x_ + k * (z - h * x_);
  const Eigen::Matrix4d ikh = Eigen::Matrix4d::Identity() - k * h;
  const Eigen::Matrix4d p = ikh * p_ * ikh.transpose() + k * r * k.transpose();
  if (!x.allFinite() || !p.allFinite()) {
    return false;
  }
  x_ = x;
  p_ = 0.5 * (p + p.transpose());
  return true;
}

}  // namespace adpilot::estimation
