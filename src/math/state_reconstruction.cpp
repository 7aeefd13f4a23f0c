// State reconstruction matrices of eq. (25).
#include "adpilot/math/state_reconstruction.hpp"

#include <Eigen/QR>
#include <Eigen/SVD>
#include <stdexcept>
#include <string>

namespace adpilot::math {

namespace {
Eigen::MatrixXd power(const Eigen::MatrixXd& a, int k) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Identity(a.rows(), a.cols());
  for (int i = 0; i < k; ++i) {
    out = out * a;
  }
  return out;
}
}  // namespace

int observability_index(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c) {
  const auto n = a.rows();
  Eigen::MatrixXd obs(0, n);
  Eigen::MatrixXd cak = c;
  for (int k = 1; k <= n; ++k) {
    Eigen::MatrixXd next(obs.rows() + c.rows(), n);
    next << obs, cak;
    obs = next;
    if (Eigen::ColPivHouseholderQR<Eigen::MatrixXd>(obs).rank() == n) {
      return k;
    }
    cak = cak * a;
  }
  return -1;
}

StateReconstruction state_reconstruction(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                         const Eigen::MatrixXd& c, int n_lag) {
  const auto n = a.rows();
  const auto m = b.cols();
  const auto r = c.rows();
  if (a.cols() != n || b.rows() != n || c.cols() != n || n_lag < 1) {
    throw std::invalid_argument("state_reconstruction: A must be n x n, B n x m, C r x n, N >= 1");
  }
  StateReconstruction s;
  s.u_n.resize(n, m * n_lag);
  s.v_n.resize(r * n_lag, n);
  s.t_n = Eigen::MatrixXd::Zero(r * n_lag, m * n_lag);
  for (int i = 0; i < n_lag; ++i) {
    s.u_n.block(0, i * m, n, m) = power(a, i) * b;
    s.v_n.block(i * r, 0, r, n) = c * power(a, n_lag - 1 - i);
  }
  // Block (row i ↔ y_{k−1−i}, column j ↔ u_{k−1−j}) is C·A^{j−i−1}·B for j > i.
  for (int i = 0; i < n_lag; ++i) {
    for (int j = i + 1; j < n_lag; ++j) {
      s.t_n.block(i * r, j * m, r, m) = c * power(a, j - i - 1) * b;
    }
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(s.v_n);
  const auto& sv = svd.singularValues();
  if (Eigen::ColPivHouseholderQR<Eigen::MatrixXd>(s.v_n).rank() < n) {
    throw std::invalid_argument(
        "state_reconstruction: V_N is rank deficient; N = " + std::to_string(n_lag) +
        " is below the observability index of (A, C)");
  }
  s.v_n_condition = sv(0) / sv(sv.size() - 1);
  // V_N⁺ = (V_NᵀV_N)⁻¹V_Nᵀ, applied through a QR solve rather than an explicit inverse.
  const Eigen::MatrixXd v_pinv =
      s.v_n.colPivHouseholderQr().solve(Eigen::MatrixXd::Identity(r * n_lag, r * n_lag));
  s.m_y = power(a, n_lag) * v_pinv;
  s.m_u = s.u_n - s.m_y * s.t_n;
  s.theta.resize(n, s.m_u.cols() + s.m_y.cols());
  s.theta << s.m_u, s.m_y;
  return s;
}

}  // namespace adpilot::math
