// Phase two of Algorithm 6: data-driven policy iteration, eqs. (63)–(75). Per sampling interval
// [t_p, t_p+1] the data are Φ_V at both ends and integrals of Φ_α Φ_αᵀ, Φ_α u_eᵀ, e eᵀ, and of
// the initial policy α_1 (which need not lie in the span of Φ_α: the first evaluation uses its
// recorded values). The learning is off-policy: (66) holds for whatever input was applied, so
// the behaviour during collection only needs to excite the system. With these integrals Θ_i and
// Γ_i of (72) follow for any Q, R and any iterate μ_i without re-simulating.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "adpilot/follow/basis.hpp"

namespace adpilot::follow {

using PolicyWeights = Eigen::Matrix<double, kFeatureAlpha, 2>;  // μ of (68): α = μᵀ Φ_α
using ValueWeights = Eigen::Matrix<double, kFeatureValue, 1>;   // ρ of (68): V = ρᵀ Φ_V
using AlphaGram = Eigen::Matrix<double, kFeatureAlpha, kFeatureAlpha>;
using AlphaInput = Eigen::Matrix<double, kFeatureAlpha, 2>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Integrals over one interval, accumulated substep by substep (trapezoid in the state; the input
// is held over a substep, as a sampled controller applies it). add_substep() is RT-safe.
class PolicyIntervalAccumulator {
 public:
  void begin(const FeatureValue& phi_value_start);
  // One substep [t, t + dt]: Φ_α, e and α_1 at both ends; u_e = u − û_d held over it.
  void add_substep(double dt_s, const FeatureAlpha& phi0, const FeatureAlpha& phi1,
                   const ErrorState& e0, const ErrorState& e1, const FollowInput& u_e_held,
                   const FollowInput& alpha1_0, const FollowInput& alpha1_1);

  FeatureValue phi_value_start = FeatureValue::Zero();
  AlphaGram phi_phi = AlphaGram::Zero();                    // ∫ Φ_α Φ_αᵀ dt
  AlphaInput phi_ue = AlphaInput::Zero();                   // ∫ Φ_α u_eᵀ dt
  AlphaInput phi_alpha1 = AlphaInput::Zero();               // ∫ Φ_α α_1ᵀ dt
  Matrix6d ee = Matrix6d::Zero();                           // ∫ e eᵀ dt
  Eigen::Matrix2d alpha1_alpha1 = Eigen::Matrix2d::Zero();  // ∫ α_1 α_1ᵀ dt
  double duration_s = 0.0;
};

// Stored intervals (storage reserved at construction).
class PolicyIterationData {
 public:
  explicit PolicyIterationData(int max_intervals);
  // Closes `acc` with Φ_V at the interval's end. False when full or not finite.
  bool add_interval(const PolicyIntervalAccumulator& acc, const FeatureValue& phi_value_end);
  int intervals() const { return static_cast<int>(phi_v_diff_.size()); }
  void clear();

  struct Interval {
    const FeatureValue& phi_v_diff;
    const PolicyIntervalAccumulator& integrals;
  };
  Interval interval(int p) const { return Interval{phi_v_diff_[p], integrals_[p]}; }

 private:
  int capacity_;
  std::vector<FeatureValue> phi_v_diff_;
  std::vector<PolicyIntervalAccumulator> integrals_;
};

struct PolicyIterationOptions {
  Matrix6d q = 10.0 * Matrix6d::Identity();  // the report's training Q = 10 I6
  Eigen::Matrix2d r = Eigen::Matrix2d::Identity();
  double tolerance = 1e-3;  // stop when ‖μ̂_{i+1} − μ̂_i‖_F < tolerance (Alg. 6 line 17)
  int max_iterations = 100;
  // The report's Φ_α ends with a constant 1. With the feedforward exact, α*(0) = 0 and the
  // constant only picks up approximation error, which shifts the closed loop's equilibrium off
  // e = 0 (measured: ~0.25 m steady spacing error on the circle). false drops it (μ̂ row 42 = 0).
  bool policy_constant = true;
  // Relative singular-value threshold for the Φ_V block of Θ_i; 0 (default) keeps the report's
  // Assumption 2 (73): all of Θ_i must have full column rank. > 0 allows Φ_V directions that the
  // data do not excite: (74) is then solved by variable projection — the Φ_V columns' singular
  // directions above threshold·σ_max span the value part, μ̂_{i+1} is the least-squares solution
  // of the remaining (projected) equations, which must have full rank (Assumption 2 for μ alone),
  // and ρ̂_i is the truncated (minimum-norm) fit. μ̂ is then exactly what (74) gives for any ρ̂ in
  // the excited span; V is only learned on that span (as the constant of Φ_V is never learned).
  // Why: data collected on a running car (re-learning, Fig. 29) keep |e3| ≈ 0.01 rad, where
  // Poly1(e)⊗CS1 and Poly2(e)⊗CS1 are polynomials in e already in Φ_V up to O(e3^4) ≈ 1e-9, so
  // a dozen Φ_V directions have σ/σ_max < 1e-12 while the μ block keeps full rank.
  double value_svd_threshold = 0.0;
  // With value_svd_threshold > 0 only: relative singular-value threshold for the projected μ
  // problem; 0 (default) demands its full rank (pivoted QR), > 0 solves it by truncated SVD
  // (minimum-norm μ̂ on the directions the data excite; the report has no such step). Why: on
  // the same on-the-fly data the μ block has full rank but condition ≈ 1e8 (e_i·sin e3 and
  // e_i·e3 of Φ_α differ by e3²/6 ≈ 1e-5); the exact solve then gives weights of 1e6–1e10 and
  // the iteration does not settle in 100 steps. With 1e-6 it keeps ~75 of 86 directions and
  // converges in 7–19 iterations (measured on `adpilot follow --scenario friction`).
  double policy_svd_threshold = 0.0;
  // The truncated solve keeps μ̂ = policy_prior on the directions it drops (μ̂ = prior + the
  // truncated least-squares correction). Re-learning passes the running policy's weights: what
  // the new data cannot tell apart stays as the earlier, richer data learned it, instead of
  // being set to zero (the minimum-norm μ̂).
  PolicyWeights policy_prior = PolicyWeights::Zero();
};

struct PolicyIterationResult {
  bool ok = false;
  bool converged = false;
  std::string message;
  PolicyWeights mu = PolicyWeights::Zero();  // the last μ̂_{i+1}
  ValueWeights rho = ValueWeights::Zero();   // the last ρ̂_i
  int iterations = 0;                        // least-squares solves (74)
  int rank = 0;                              // of the equilibrated Θ_1
  int unknowns = kFeatureValue + 2 * kFeatureAlpha;
  double condition = 0.0;  // of the equilibrated Θ_1
  // With value_svd_threshold > 0: the rank kept of the equilibrated Φ_V block (of kFeatureValue)
  // and the rank and condition of the projected μ problem of the first iteration; rank is then
  // value_rank + policy_rank. Otherwise value_rank = -1.
  int value_rank = -1;
  int policy_rank = 0;
  double policy_condition = 0.0;
  std::vector<double> mu_norms, rho_norms, mu_changes;  // Fig. 23, per iteration
};

// Validates Q (symmetric positive semi-definite... must be symmetric with a positive diagonal),
// R (symmetric positive definite); empty when fine.
std::string validate(const PolicyIterationOptions& o);

// Algorithm 6 lines 13–17: (72) → (74) → (75) until the weights settle. Θ_i is column-equilibrated
// and solved by a rank-revealing QR. Setup-time code (allocates).
PolicyIterationResult learn_policy(const PolicyIterationData& data,
                                   const PolicyIterationOptions& options);

}  // namespace adpilot::follow
