// Definitions of StateFeedbackLearner's heavy members. Included by the one translation unit
// that instantiates the learner (src/adp/state_feedback_learner.cpp) and by code that needs a
// dimension not instantiated there; everyone else includes state_feedback_learner.hpp only.
#pragma once

#include "adpilot/adp/detail/equilibrated_solve.hpp"
#include "adpilot/adp/detail/learner_common.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"

namespace adpilot::adp {
template <int N, int M>
StateFeedbackLearner<N, M>::StateFeedbackLearner(const StateMatrix& q, const InputMatrix& r,
                                                 const LearnerOptions& options)
    : q_(q), r_(r), options_(options) {
  detail::check_weights(q, r, options, kMaxIterations, "Q");
  reset();
}

template <int N, int M>
bool StateFeedbackLearner<N, M>::add_sample(const State& x, const Input& u,
                                            const State& x_next) noexcept {
  if (!x.allFinite() || !u.allFinite() || !x_next.allFinite()) {
    ++rejected_;
    return false;
  }
  Feature phi;
  const auto vx = math::vecv<N>(x);
  phi.template segment<kDn>(0) = math::vecv<N>(x_next) - vx;
  phi.template segment<kDn>(kDn) = vx;
  phi.template segment<kNM>(2 * kDn) = math::kron<N, M>(x, u);
  phi.template segment<kDm>(2 * kDn + kNM) = math::vecv<M>(u);
  givens_update(phi);
  ++samples_;
  return true;
}

template <int N, int M>
RankReport StateFeedbackLearner<N, M>::rank() const noexcept {
  // Columns of Φ for vecv(x), x⊗u, vecv(u) are the last kUnknowns columns.
  return detail::column_rank(Regression(r_factor_.template rightCols<kUnknowns>()),
                             options_.rank_tolerance);
}

template <int N, int M>
typename StateFeedbackLearner<N, M>::Result StateFeedbackLearner<N, M>::learn(
    const Gain& k0) const noexcept {
  Result result;
  result.rank = rank();
  result.k_history[0] = k0;
  if (!k0.allFinite()) {
    return fail(result, LearnStatus::kNumericalFailure, "K0 is not finite");
  }
  if (!result.rank.satisfied()) {
    return fail(result, LearnStatus::kInsufficientExcitation,
                "rank condition (17) not met: collect more samples or raise the exploration");
  }
  Gain k = k0;
  StateMatrix p_previous = StateMatrix::Zero();
  for (int j = 0; j < options_.max_iterations; ++j) {
    Transform t;
    Feature rhs;
    build_transform(k, &t, &rhs);
    Regression a = r_factor_ * t;
    const Feature b = r_factor_ * rhs;
    Unknowns theta;
    switch (detail::equilibrated_solve(a, b, options_.rank_tolerance, &theta)) {
      case detail::SolveStatus::kOk:
        break;
      case detail::SolveStatus::kZeroColumn:
        return fail(result, LearnStatus::kInsufficientExcitation,
                    "a regressor column of eq. (16) is zero: data not exciting enough");
      case detail::SolveStatus::kRankDeficient:
        return fail(result, LearnStatus::kInsufficientExcitation,
                    "eq. (16) is rank deficient for this policy: data not exciting enough");
      case detail::SolveStatus::kNonFinite:
        return fail(result, LearnStatus::kNumericalFailure, "non-finite least-squares solution");
    }
    const StateMatrix p = math::unvecs<N>(theta.template segment<kDn>(0));
    const Gain g = math::unvec<M, N>(theta.template segment<kNM>(kDn));             // BᵀP_jA
    const InputMatrix h = math::unvecs<M>(theta.template segment<kDm>(kDn + kNM));  // BᵀP_jB
    result.p = p;
    result.iterations = j + 1;
    // An indefinite intermediate P_j (noise in the first evaluations of a barely stabilising
    // K0) is counted, not fatal: the improvement step is a Newton step on the Riccati equation
    // and corrects it, as long as R + BᵀP_jB stays positive definite. Only the final P must be
    // positive definite (checked after the loop).
    if (Eigen::LLT<StateMatrix>(p).info() != Eigen::Success) {
      ++result.indefinite_evaluations;
    }
    const InputMatrix s = r_ + h;
    Eigen::LLT<InputMatrix> s_llt(s);
    if (s_llt.info() != Eigen::Success) {
      return fail(result, LearnStatus::kNotStabilising, "R + B'PB is not positive definite");
    }
    k = s_llt.solve(g);  // K_{j+1} = (R + BᵀP_jB)⁻¹BᵀP_jA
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
  if (Eigen::LLT<StateMatrix>(result.p).info() != Eigen::Success) {
    // A converged indefinite P solves the Riccati equation but is not its stabilising solution.
    return fail(result, LearnStatus::kNotStabilising,
                "the final P is not positive definite: K0 does not stabilise the plant, or the "
                "data are too noisy");
  }
  result.status = LearnStatus::kOk;
  result.message = result.converged ? "converged" : "stopped at max_iterations";
  return result;
}

template <int N, int M>
void StateFeedbackLearner<N, M>::givens_update(Feature phi) noexcept {
  detail::givens_update<kFeatures>(r_factor_, phi);
}

template <int N, int M>
void StateFeedbackLearner<N, M>::build_transform(const Gain& k, Transform* t,
                                                 Feature* rhs) const noexcept {
  t->setZero();
  rhs->setZero();
  constexpr int kRowDelta = 0, kRowXx = kDn, kRowXu = 2 * kDn, kRowUu = 2 * kDn + kNM;
  constexpr int kColP = 0, kColG = kDn, kColH = kDn + kNM;
  // Δ_xx·vecs(P_j).
  t->template block<kDn, kDn>(kRowDelta, kColP).setIdentity();
  // −2(x⊗u)·vec(G) − 2(x⊗K_jx)·vec(G); entry i·M + a of x⊗K_jx is x_i(K_j,a·x).
  for (int i = 0; i < N; ++i) {
    for (int a = 0; a < M; ++a) {
      const int col = kColG + i * M + a;
      (*t)(kRowXu + i * M + a, col) = -2.0;
      StateMatrix outer = StateMatrix::Zero();
      outer.row(i) = k.row(a);
      t->template block<kDn, 1>(kRowXx, col) = -2.0 * detail::quadratic_coefficients<N>(outer);
    }
  }
  // (vecv(K_jx) − vecv(u))·vecs(H); entry (a, b) of vecv(K_jx) is xᵀK_aᵀK_b x.
  int h = 0;
  for (int a = 0; a < M; ++a) {
    for (int b = a; b < M; ++b) {
      const StateMatrix outer = k.row(a).transpose() * k.row(b);
      t->template block<kDn, 1>(kRowXx, kColH + h) = detail::quadratic_coefficients<N>(outer);
      (*t)(kRowUu + h, kColH + h) = -1.0;
      ++h;
    }
  }
  // Right-hand side −x_kᵀ(Q + K_jᵀRK_j)x_k.
  const StateMatrix qj = q_ + k.transpose() * r_ * k;
  rhs->template segment<kDn>(kRowXx) = -math::vecs<N>(qj);
}

}  // namespace adpilot::adp
