// Kalman filter for eqs. (1)–(2)'s lateral state on an identified model (lateral_observer.hpp).
#include "adpilot/estimation/lateral_observer.hpp"

#include <Eigen/Cholesky>
#include <cmath>

namespace adpilot::estimation {

void LateralObserver::initialise(const Eigen::Vector4d& x, const Eigen::Matrix4d& p,
                                 double delta_rad) noexcept {
  z_.head<4>() = x;
  z_(4) = delta_rad;
  p_.setZero();
  p_.topLeftCorner<4, 4>() = 0.5 * (p + p.transpose());
  p_(1, 1) += config_.x2_initial_std_mps * config_.x2_initial_std_mps;
  p_(4, 4) = config_.delta_initial_std_rad * config_.delta_initial_std_rad;
  initialised_ = true;
}

void LateralObserver::predict(const Eigen::Matrix4d& a, const Eigen::Vector4d& b,
                              double u_rad) noexcept {
  // Without a servo δ = u: F = [[A, 0], [0, 0]], G = [B; 1].
  Matrix5 f = Matrix5::Zero();
  f.topLeftCorner<4, 4>() = a;
  Vector5 g;
  g << b, 1.0;
  predict_z(f, g, u_rad);
  p_(4, 4) = 0.0;  // δ is u exactly
  p_.topRightCorner<4, 1>().setZero();
  p_.bottomLeftCorner<1, 4>().setZero();
}

void LateralObserver::predict(const Matrix5& f, const Vector5& g, double u_rad) noexcept {
  predict_z(f, g, u_rad);
  p_(4, 4) += config_.delta_process_std_rad * config_.delta_process_std_rad;
}

void LateralObserver::predict_z(const Matrix5& f, const Vector5& g, double u_rad) noexcept {
  z_ = f * z_ + g * u_rad;
  p_ = f * p_ * f.transpose();
  p_(1, 1) += config_.x2_process_std_mps * config_.x2_process_std_mps;
  p_(3, 3) += config_.x4_process_std_radps * config_.x4_process_std_radps;
}

bool LateralObserver::update(const Eigen::Vector4d& measured,
                             const Eigen::Matrix4d& covariance) noexcept {
  constexpr int kRows[3] = {0, 2, 3};  // x1, x3, x4: measured; x2 and δ are not
  const double floors[3] = {config_.x1_min_std_m, config_.x3_min_std_rad, config_.x4_min_std_radps};
  Eigen::Matrix<double, 3, 5> h = Eigen::Matrix<double, 3, 5>::Zero();
  Eigen::Vector3d y;
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    h(i, kRows[i]) = 1.0;
    y(i) = measured(kRows[i]);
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
  const Eigen::Matrix<double, 5, 3> k = llt.solve(h * p_).transpose();
  const Vector5 z = z_ + k * (y - h * z_);
  const Matrix5 ikh = Matrix5::Identity() - k * h;
  const Matrix5 p = ikh * p_ * ikh.transpose() + k * r * k.transpose();
  if (!z.allFinite() || !p.allFinite()) {
    return false;
  }
  z_ = z;
  p_ = 0.5 * (p + p.transpose());
  return true;
}

}  // namespace adpilot::estimation
