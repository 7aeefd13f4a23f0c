// Definitions of OutputFeedbackLearner's members. Included by the translation units that
// instantiate the learner (src/adp/output_feedback_learner*.cpp) and by code that needs a size
// not instantiated there; everyone else includes output_feedback_learner.hpp only.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "adpilot/adp/detail/equilibrated_solve.hpp"
#include "adpilot/adp/detail/learner_common.hpp"
#include "adpilot/adp/output_feedback_learner.hpp"

namespace adpilot::adp {
namespace detail {

// Relative tolerance of the P̃ ⪰ 0 test: the n − p1 zero eigenvalues of ΘᵀPΘ come out of the
// least squares as ±(rounding × cond), far below this.
constexpr double kSemidefiniteTolerance = 1e-7;

}  // namespace detail

template <int M, int R, int Nobs>
OutputFeedbackLearner<M, R, Nobs>::OutputFeedbackLearner(const OutputMatrix& q,
                                                         const InputMatrix& r,
                                                         const LearnerOptions& options)
    : q_(q), r_(r), options_(options) {
  detail::check_weights(q, r, options, kMaxIterations, "Q (on y)");
  reset();
}

template <int M, int R, int Nobs>
typename OutputFeedbackLearner<M, R, Nobs>::Z OutputFeedbackLearner<M, R, Nobs>::shift(
    const Z& z, const Input& u, const Output& y) noexcept {
  Z next;
  constexpr int kY = M * Nobs;  // start of the y block
  next.template segment<M>(0) = u;
  next.template segment<R>(kY) = y;
  for (int i = 1; i < Nobs; ++i) {
    next.template segment<M>(i * M) = z.template segment<M>((i - 1) * M);
    next.template segment<R>(kY + i * R) = z.template segment<R>(kY + (i - 1) * R);
  }
  return next;
}

template <int M, int R, int Nobs>
bool OutputFeedbackLearner<M, R, Nobs>::add_sample(const Input& u, const Output& y) noexcept {
  if (!u.allFinite() || !y.allFinite()) {
    ++rejected_;
    history_ = 0;  // z would contain the bad row for the next Nobs steps
    return false;
  }
  if (history_ == Nobs) {
    add_transition(z_, u, y);
  } else {
    ++history_;
  }
  z_ = shift(z_, u, y);
  return true;
}

template <int M, int R, int Nobs>
bool OutputFeedbackLearner<M, R, Nobs>::add_transition(const Z& z, const Input& u,
                                                       const Output& y) noexcept {
  if (!z.allFinite() || !u.allFinite() || !y.allFinite()) {
    ++rejected_;
    return false;
  }
  Feature phi;
  const auto vz = math::vecv<kZ>(z);
  phi.template segment<kDz>(0) = math::vecv<kZ>(shift(z, u, y)) - vz;
  phi.template segment<kDz>(kDz) = vz;
  phi.template segment<kZM>(2 * kDz) = math::kron<kZ, M>(z, u);
  phi.template segment<kDm>(2 * kDz + kZM) = math::vecv<M>(u);
  phi.template segment<kDy>(2 * kDz + kZM + kDm) = math::vecv<R>(y);
  givens_update(phi);
  ++samples_;
  return true;
}

template <int M, int R, int Nobs>
RankReport OutputFeedbackLearner<M, R, Nobs>::rank() const noexcept {
  // I_z, I_{z,u}, I_u are the columns kDz … kDz + kUnknowns − 1 of Φ.
  return detail::column_rank(Transform(r_factor_.template block<kFeatures, kUnknowns>(0, kDz)),
                             options_.rank_tolerance);
}

template <int M, int R, int Nobs>
bool OutputFeedbackLearner<M, R, Nobs>::positive_semidefinite(const ZMatrix& p) noexcept {
  const Eigen::SelfAdjointEigenSolver<ZMatrix> eig(p, Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success) {
    return false;
  }
  const auto& lambda = eig.eigenvalues();  // ascending
  const double largest = lambda(kZ - 1);
  return largest > 0.0 && lambda(0) >= -detail::kSemidefiniteTolerance * largest;
}

template <int M, int R, int Nobs>
typename OutputFeedbackLearner<M, R, Nobs>::Result OutputFeedbackLearner<M, R, Nobs>::learn(
    const Gain& k0) const noexcept {
  Result result;
  result.rank = rank();
  result.k_history[0] = k0;
  if (!k0.allFinite()) {
    return fail(result, LearnStatus::kNumericalFailure, "K0 is not finite");
  }
  if (!result.rank.satisfied()) {
    return fail(result, LearnStatus::kInsufficientExcitation,
                "rank condition (30) not met: collect more samples or raise the exploration "
                "(and check that r*N = n)");
  }
  Gain k = k0;
  ZMatrix p_previous = ZMatrix::Zero();
  for (int j = 0; j < options_.max_iterations; ++j) {
    Transform t;
    Feature rhs;
    build_transform(k, &t, &rhs);
    Transform a = r_factor_ * t;
    const Feature b = r_factor_ * rhs;
    Unknowns theta;
    switch (detail::equilibrated_solve(a, b, options_.rank_tolerance, &theta)) {
      case detail::SolveStatus::kOk:
        break;
      case detail::SolveStatus::kZeroColumn:
        return fail(result, LearnStatus::kInsufficientExcitation,
                    "a regressor column of eq. (29) is zero: data not exciting enough");
      case detail::SolveStatus::kRankDeficient:
        return fail(result, LearnStatus::kInsufficientExcitation,
                    "eq. (29) is rank deficient for this policy: data not exciting enough");
      case detail::SolveStatus::kNonFinite:
        return fail(result, LearnStatus::kNumericalFailure, "non-finite least-squares solution");
    }
    const ZMatrix p = math::unvecs<kZ>(theta.template segment<kDz>(0));
    const Gain g1 = math::unvec<M, kZ>(theta.template segment<kZM>(kDz));            // Γ1j
    const InputMatrix g2 = math::unvecs<M>(theta.template segment<kDm>(kDz + kZM));  // Γ2j
    result.p = p;
    result.iterations = j + 1;
    // As in Algorithm 2: an indefinite intermediate P̃_j (noise, barely stabilising K̃0) is
    // counted, not fatal, because the improvement step corrects it; only the final one counts.
    if (!positive_semidefinite(p)) {
      ++result.indefinite_evaluations;
    }
    const InputMatrix s = r_ + g2;
    Eigen::LLT<InputMatrix> s_llt(s);
    if (s_llt.info() != Eigen::Success) {
      return fail(result, LearnStatus::kNotStabilising, "R + Gamma2 is not positive definite");
    }
    k = s_llt.solve(g1);  // K̃_{j+1} = (R + Γ2j)⁻¹Γ1j (Algorithm 4, step 3)
    if (!k.allFinite()) {
      return fail(result, LearnStatus::kNumericalFailure, "non-finite gain");
    }
    result.k = k;
    result.k_history[j + 1] = k;
    if (j > 0) {
      const double dp = (p - p_previous).norm();
      result.delta_p[j - 1] = dp;
      if (dp < options_.epsilon) {
        result.converged = true;
        break;
      }
    }
    p_previous = p;
  }
  if (!positive_semidefinite(result.p)) {
    return fail(result, LearnStatus::kNotStabilising,
                "the final P is not positive semidefinite: K0 does not stabilise the plant, or "
                "the data are too noisy");
  }
  result.status = LearnStatus::kOk;
  result.message = result.converged ? "converged" : "stopped at max_iterations";
  return result;
}

template <int M, int R, int Nobs>
void OutputFeedbackLearner<M, R, Nobs>::givens_update(Feature phi) noexcept {
  detail::givens_update<kFeatures>(r_factor_, phi);
}

template <int M, int R, int Nobs>
void OutputFeedbackLearner<M, R, Nobs>::build_transform(const Gain& k, Transform* t,
                                                        Feature* rhs) const noexcept {
  t->setZero();
  rhs->setZero();
  constexpr int kRowDelta = 0, kRowZz = kDz, kRowZu = 2 * kDz, kRowUu = 2 * kDz + kZM;
  constexpr int kRowYy = 2 * kDz + kZM + kDm;
  constexpr int kColP = 0, kColG1 = kDz, kColG2 = kDz + kZM;
  // Δ_z·vecs(P̃_j), the left-hand side of eq. (28).
  t->template block<kDz, kDz>(kRowDelta, kColP).setIdentity();
  // −2(z⊗u)·vec(Γ1) − 2(z⊗K̃_jz)·vec(Γ1); entry i·M + a of z⊗K̃_jz is z_i(K̃_j,a·z), and
  // vec(Γ1) (column-major, Γ1 is M×p1) has Γ1(a, i) at i·M + a.
  for (int i = 0; i < kZ; ++i) {
    for (int a = 0; a < M; ++a) {
      const int col = kColG1 + i * M + a;
      (*t)(kRowZu + i * M + a, col) = -2.0;
      ZMatrix outer = ZMatrix::Zero();
      outer.row(i) = k.row(a);
      t->template block<kDz, 1>(kRowZz, col) = -2.0 * detail::quadratic_coefficients<kZ>(outer);
    }
  }
  // (vecv(K̃_jz) − vecv(u))·vecs(Γ2); entry (a, b) of vecv(K̃_jz) is zᵀK̃_aᵀK̃_b z.
  int h = 0;
  for (int a = 0; a < M; ++a) {
    for (int b = a; b < M; ++b) {
      const ZMatrix outer = k.row(a).transpose() * k.row(b);
      t->template block<kDz, 1>(kRowZz, kColG2 + h) = detail::quadratic_coefficients<kZ>(outer);
      (*t)(kRowUu + h, kColG2 + h) = -1.0;
      ++h;
    }
  }
  // Right-hand side of eq. (29): −y_kᵀQy_k − z_kᵀK̃_jᵀRK̃_jz_k.
  const ZMatrix rk = k.transpose() * r_ * k;
  rhs->template segment<kDz>(kRowZz) = -math::vecs<kZ>(rk);
  rhs->template segment<kDy>(kRowYy) = -math::vecs<R>(q_);
}

}  // namespace adpilot::adp
