// Phase two of Algorithm 6: data-driven policy iteration, eqs. (63)–(75).
#include "adpilot/follow/policy_iteration.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace adpilot::follow {

void PolicyIntervalAccumulator::begin(const FeatureValue& phi_value_start_in) {
  phi_value_start = phi_value_start_in;
  phi_phi.setZero();
  phi_ue.setZero();
  phi_alpha1.setZero();
  ee.setZero();
  alpha1_alpha1.setZero();
  duration_s = 0.0;
}

void PolicyIntervalAccumulator::add_substep(double dt_s, const FeatureAlpha& phi0,
                                            const FeatureAlpha& phi1, const ErrorState& e0,
                                            const ErrorState& e1, const FollowInput& u_e_held,
                                            const FollowInput& alpha1_0,
                                            const FollowInput& alpha1_1) {
  const double h = 0.5 * dt_s;
  phi_phi.noalias() += h * (phi0 * phi0.transpose() + phi1 * phi1.transpose());
  phi_ue.noalias() += h * (phi0 + phi1) * u_e_held.transpose();
  phi_alpha1.noalias() += h * (phi0 * alpha1_0.transpose() + phi1 * alpha1_1.transpose());
  ee.noalias() += h * (e0 * e0.transpose() + e1 * e1.transpose());
  alpha1_alpha1.noalias() +=
      h * (alpha1_0 * alpha1_0.transpose() + alpha1_1 * alpha1_1.transpose());
  duration_s += dt_s;
}

PolicyIterationData::PolicyIterationData(int max_intervals) : capacity_(max_intervals) {
  if (max_intervals < 1) {
    throw std::invalid_argument("PolicyIterationData needs max_intervals >= 1");
  }
  phi_v_diff_.reserve(static_cast<std::size_t>(max_intervals));
  integrals_.reserve(static_cast<std::size_t>(max_intervals));
}

bool PolicyIterationData::add_interval(const PolicyIntervalAccumulator& acc,
                                       const FeatureValue& phi_value_end) {
  if (intervals() >= capacity_ || !phi_value_end.allFinite() || !acc.phi_phi.allFinite() ||
      !acc.phi_ue.allFinite() || !acc.phi_alpha1.allFinite() || !acc.ee.allFinite() ||
      !acc.alpha1_alpha1.allFinite() || !acc.phi_value_start.allFinite()) {
    return false;
  }
  phi_v_diff_.push_back(phi_value_end - acc.phi_value_start);
  integrals_.push_back(acc);
  return true;
}

void PolicyIterationData::clear() {
  phi_v_diff_.clear();
  integrals_.clear();
}

std::string validate(const PolicyIterationOptions& o) {
  if (!o.q.allFinite() || !o.r.allFinite())
    return "Q and R must be finite";
  if (!o.q.isApprox(o.q.transpose(), 1e-12))
    return "Q must be symmetric";
  if (!o.r.isApprox(o.r.transpose(), 1e-12))
    return "R must be symmetric";
  Eigen::SelfAdjointEigenSolver<Matrix6d> eq(o.q);
  if (!(eq.eigenvalues().minCoeff() > 0.0))
    return "Q must be positive definite";
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> er(o.r);
  if (!(er.eigenvalues().minCoeff() > 0.0))
    return "R must be positive definite";
  if (!std::isfinite(o.tolerance) || !(o.tolerance > 0.0))
    return "tolerance must be > 0";
  if (o.max_iterations < 1 || o.max_iterations > 1000)
    return "max_iterations must be in 1..1000";
  if (!std::isfinite(o.value_svd_threshold) || o.value_svd_threshold < 0.0 ||
      o.value_svd_threshold >= 1.0)
    return "value_svd_threshold must be in [0, 1)";
  if (!std::isfinite(o.policy_svd_threshold) || o.policy_svd_threshold < 0.0 ||
      o.policy_svd_threshold >= 1.0)
    return "policy_svd_threshold must be in [0, 1)";
  if (!o.policy_prior.allFinite())
    return "policy_prior must be finite";
  if (o.policy_svd_threshold > 0.0 && o.value_svd_threshold <= 0.0)
    return "policy_svd_threshold needs value_svd_threshold > 0 (the projected solve)";
  return "";
}

namespace {

constexpr int kNv = kFeatureValue;
constexpr int kNa = kFeatureAlpha;
constexpr int kCols = kNv + 2 * kNa;

// (72): Θ_i and Γ_i of iteration i from the recorded intervals, for the policy α̂_i = μᵀΦ_α (the
// recorded α_1 on the first iteration).
void build_system(const PolicyIterationData& data, const PolicyIterationOptions& options,
                  const PolicyWeights& mu, bool first, Eigen::MatrixXd& theta,
                  Eigen::VectorXd& gamma) {
  const int rows = data.intervals();
  const int nv = kNv;
  const int na = kNa;
  const Eigen::Matrix2d& r = options.r;
  for (int p = 0; p < rows; ++p) {
    const auto iv = data.interval(p);
    const PolicyIntervalAccumulator& in = iv.integrals;
    AlphaInput int_nu;  // ∫ Φ_α ν̂_iᵀ dt with ν̂_i = u_e − α̂_i
    double alpha_cost;  // ∫ α̂_iᵀ R α̂_i dt
    if (first) {
      int_nu = in.phi_ue - in.phi_alpha1;
      alpha_cost = (r * in.alpha1_alpha1).trace();
    } else {
      const AlphaInput g_mu = in.phi_phi * mu;
      int_nu = in.phi_ue - g_mu;
      alpha_cost = (r * (mu.transpose() * g_mu)).trace();
    }
    theta.block(p, 0, 1, nv) = iv.phi_v_diff.transpose();
    // 2∫(ν̂ᵀR) ⊗ Φ_αᵀ dt: block j is 2 Σ_l R_lj ∫ ν̂_l Φ_αᵀ dt.
    const AlphaInput weighted = 2.0 * int_nu * r;
    theta.block(p, nv, 1, na) = weighted.col(0).transpose();
    theta.block(p, nv + na, 1, na) = weighted.col(1).transpose();
    gamma(p) = -(options.q * in.ee).trace() - alpha_cost;
  }
}

// The Φ_V block's truncated SVD, factored once (it is the same in every iteration).
struct ValueBasis {
  Eigen::MatrixXd u_v, v_over_s;  // U_r and V_r Σ_r⁻¹
  Eigen::VectorXd scale_v;
};

// The policy weights by a truncated SVD of the projected, scaled policy block (policy_svd_threshold
// > 0): the prior plus the truncated correction of its residual, in the scaled unknowns
// y = μ̂ / scale_b.
Eigen::VectorXd truncated_policy_weights(const Eigen::MatrixXd& b_perp,
                                         const Eigen::VectorXd& g_perp,
                                         const Eigen::VectorXd& scale_b,
                                         const PolicyIterationOptions& options, bool first,
                                         PolicyIterationResult& result) {
  const int na = kNa;
  Eigen::VectorXd mu_vec(2 * na);
  const Eigen::BDCSVD<Eigen::MatrixXd> sv_b(b_perp, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& sb = sv_b.singularValues();
  int kept = 0;
  while (kept < 2 * na && sb(kept) > options.policy_svd_threshold * sb(0)) {
    ++kept;
  }
  if (first) {
    result.policy_rank = kept;
    result.rank = result.value_rank + kept;
  }
  Eigen::VectorXd prior(2 * na);
  prior << options.policy_prior.col(0), options.policy_prior.col(1);
  const Eigen::VectorXd prior_y = scale_b.cwiseInverse().cwiseProduct(prior);
  mu_vec =
      prior_y + sv_b.matrixV().leftCols(kept) *
                    (sb.head(kept).cwiseInverse().asDiagonal() *
                     (sv_b.matrixU().leftCols(kept).transpose() * (g_perp - b_perp * prior_y)));
  return mu_vec;
}

// One solve by variable projection (see PolicyIterationOptions::value_svd_threshold): μ from the
// equations with the excited value directions projected out, then ρ̂ by the truncated fit of what
// the policy terms leave of Γ_i. False (and result.message) when Assumption 2 fails.
bool solve_projected(const Eigen::MatrixXd& theta, const Eigen::VectorXd& gamma,
                     const Eigen::MatrixXd& ts, const Eigen::VectorXd& scale,
                     const PolicyIterationOptions& options, bool first, int it, ValueBasis& vb,
                     Eigen::VectorXd& x, PolicyIterationResult& result) {
  const int nv = kNv;
  const int na = kNa;
  const int cols = kCols;
  Eigen::MatrixXd& u_v = vb.u_v;
  Eigen::MatrixXd& v_over_s = vb.v_over_s;
  Eigen::VectorXd& scale_v = vb.scale_v;
  // Variable projection (see PolicyIterationOptions::value_svd_threshold). The Φ_V block of
  // Θ_i is the same in every iteration: factor it once.
  if (first) {
    const Eigen::BDCSVD<Eigen::MatrixXd> sv_v(ts.leftCols(nv),
                                              Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXd& s = sv_v.singularValues();
    int kept = 0;
    while (kept < nv && s(kept) > options.value_svd_threshold * s(0)) {
      ++kept;
    }
    u_v = sv_v.matrixU().leftCols(kept);
    v_over_s = sv_v.matrixV().leftCols(kept) * s.head(kept).cwiseInverse().asDiagonal();
    scale_v = scale.head(nv);
    result.value_rank = kept;
  }
  // μ from the equations with the excited value directions projected out.
  const Eigen::MatrixXd b_raw = theta.rightCols(2 * na);
  Eigen::MatrixXd b_perp = b_raw - u_v * (u_v.transpose() * b_raw);
  const Eigen::VectorXd g_perp = gamma - u_v * (u_v.transpose() * gamma);
  Eigen::VectorXd scale_b(2 * na);
  for (int j = 0; j < 2 * na; ++j) {
    const double n = b_perp.col(j).norm();
    scale_b(j) = n > 0.0 ? 1.0 / n : 1.0;
  }
  b_perp = b_perp * scale_b.asDiagonal();
  if (!options.policy_constant) {
    b_perp.col(na - 1).setZero();
    b_perp.col(2 * na - 1).setZero();
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr_b(b_perp);
  qr_b.setThreshold(1e-13);
  const int needed_mu = options.policy_constant ? 2 * na : 2 * na - 2;
  if (first) {
    const Eigen::VectorXd sv = Eigen::BDCSVD<Eigen::MatrixXd>(ts).singularValues();
    result.condition =
        sv(cols - 1) > 0.0 ? sv(0) / sv(cols - 1) : std::numeric_limits<double>::infinity();
    const Eigen::VectorXd sb = Eigen::BDCSVD<Eigen::MatrixXd>(b_perp).singularValues();
    result.policy_condition = sb(needed_mu - 1) > 0.0 ? sb(0) / sb(needed_mu - 1)
                                                      : std::numeric_limits<double>::infinity();
    result.policy_rank = static_cast<int>(qr_b.rank());
    result.rank = result.value_rank + result.policy_rank;
    result.unknowns = nv + needed_mu;
  }
  if (options.policy_svd_threshold <= 0.0 && qr_b.rank() < needed_mu) {
    result.message = "Assumption 2 fails for the policy weights: the projected Θ has rank " +
                     std::to_string(qr_b.rank()) + " < " + std::to_string(needed_mu) +
                     " (more or richer exploration needed)";
    result.iterations = it;
    return false;
  }
  Eigen::VectorXd mu_vec(2 * na);
  if (options.policy_svd_threshold > 0.0) {
    mu_vec = truncated_policy_weights(b_perp, g_perp, scale_b, options, first, result);
    mu_vec = scale_b.asDiagonal() * mu_vec;
  } else {
    mu_vec = scale_b.asDiagonal() * qr_b.solve(g_perp);
  }
  if (!options.policy_constant) {
    mu_vec(na - 1) = 0.0;
    mu_vec(2 * na - 1) = 0.0;
  }
  // ρ̂: the truncated fit of what the policy terms leave of Γ_i.
  const Eigen::VectorXd rest = gamma - b_raw * mu_vec;
  x.head(nv) = scale_v.asDiagonal() * (v_over_s * (u_v.transpose() * rest));
  x.tail(2 * na) = mu_vec;
  return true;
}

// One solve of (74) by column-pivoted QR on the scaled Θ_i. False (and result.message) when
// Assumption 2 fails.
bool solve_direct(Eigen::MatrixXd& ts, const Eigen::VectorXd& gamma, const Eigen::VectorXd& scale,
                  const PolicyIterationOptions& options, bool first, int it, Eigen::VectorXd& x,
                  PolicyIterationResult& result) {
  const int nv = kNv;
  const int na = kNa;
  const int cols = kCols;
  if (!options.policy_constant) {
    // Drop the columns of the constant basis function (index na − 1 in both input blocks);
    // they are re-inserted as zeros below.
    ts.col(nv + na - 1).setZero();
    ts.col(nv + 2 * na - 1).setZero();
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(ts);
  qr.setThreshold(1e-13);
  const int needed = options.policy_constant ? cols : cols - 2;
  if (first) {
    const Eigen::VectorXd sv = Eigen::BDCSVD<Eigen::MatrixXd>(ts).singularValues();
    result.condition =
        sv(needed - 1) > 0.0 ? sv(0) / sv(needed - 1) : std::numeric_limits<double>::infinity();
  }
  if (first) {
    result.rank = static_cast<int>(qr.rank());
    result.unknowns = needed;
  }
  if (qr.rank() < needed) {
    result.message = "Assumption 2 fails: Θ has rank " + std::to_string(qr.rank()) + " < " +
                     std::to_string(needed) + " (more or richer exploration needed)";
    result.iterations = it;
    return false;
  }
  x = qr.solve(gamma);  // (74)
  if (!options.policy_constant) {
    x(nv + na - 1) = 0.0;  // a zero column gets a zero weight from the pivoted QR
    x(nv + 2 * na - 1) = 0.0;
  }
  x = scale.asDiagonal() * x;
  return true;
}

}  // namespace

PolicyIterationResult learn_policy(const PolicyIterationData& data,
                                   const PolicyIterationOptions& options) {
  PolicyIterationResult result;
  const std::string bad = validate(options);
  if (!bad.empty()) {
    result.message = bad;
    return result;
  }
  const int rows = data.intervals();
  const int nv = kFeatureValue;
  const int na = kFeatureAlpha;
  const int cols = nv + 2 * na;
  if (rows < cols) {
    result.message = "phase two needs at least " + std::to_string(cols) +
                     " intervals (the unknowns of (71)), got " + std::to_string(rows);
    return result;
  }
  Eigen::MatrixXd theta(rows, cols);
  Eigen::VectorXd gamma(rows);
  Eigen::VectorXd scale(cols);
  PolicyWeights mu = PolicyWeights::Zero();
  bool first = true;  // iteration 1 evaluates the recorded initial policy α_1
  const bool projected = options.value_svd_threshold > 0.0;
  ValueBasis value_basis;  // the projected solve's factorisation of the Φ_V block

  for (int it = 0; it < options.max_iterations; ++it) {
    build_system(data, options, mu, first, theta, gamma);
    for (int j = 0; j < cols; ++j) {
      const double n = theta.col(j).norm();
      scale(j) = n > 0.0 ? 1.0 / n : 1.0;
    }
    Eigen::MatrixXd ts = theta * scale.asDiagonal();
    Eigen::VectorXd x(cols);
    const bool solved = projected ? solve_projected(theta, gamma, ts, scale, options, first, it,
                                                    value_basis, x, result)
                                  : solve_direct(ts, gamma, scale, options, first, it, x, result);
    if (!solved) {
      return result;
    }
    if (!x.allFinite()) {
      result.message = "policy iteration produced non-finite weights";
      result.iterations = it;
      return result;
    }
    PolicyWeights next;
    next.col(0) = x.segment(nv, na);
    next.col(1) = x.segment(nv + na, na);
    result.rho = x.head(nv);
    result.iterations = it + 1;
    result.mu_norms.push_back(next.norm());
    result.rho_norms.push_back(result.rho.norm());
    const double change = first ? std::numeric_limits<double>::infinity() : (next - mu).norm();
    result.mu_changes.push_back(change);
    mu = next;
    first = false;
    if (change < options.tolerance) {
      result.converged = true;
      break;
    }
  }
  result.mu = mu;
  result.ok = true;
  if (!result.converged) {
    result.message = "max_iterations reached before ‖μ_{i+1} − μ_i‖ < tolerance";
  }
  return result;
}

}  // namespace adpilot::follow
