// The follower's controller u = û_d + u_e (Fig. 20): the learned feedforward (61) plus a
// feedback policy α(χ_L, e) — either the initial controller of Algorithm 6 (feedback
// linearisation of the look-ahead point with estimated parameters) or a learned one
// α̂ = μ̂ᵀ Φ_α (75). compute() is allocation-free and RT-safe.
#pragma once

#include "adpilot/follow/feedforward.hpp"
#include "adpilot/follow/geometry.hpp"
#include "adpilot/follow/policy_iteration.hpp"

namespace adpilot::follow {

// The initial admissible controller α_1 (report §2.5.1: "feedback linearization ... leveraging
// an estimated value of the vehicle's dynamic parameters"). Derived here from (33), (34), (39),
// (41) (the report gives no formula):
//   Ḣ = (v_F + t_s u1)·t_F + d·θ̇_F·n_F with t_F, n_F the unit tangent/normal of θ_F = φ_F + β_F,
//   θ̇_F = ω_F + β̇_F = ω_F + f̂_2(v_F, ω_F) + ĝ_21(v_F) δ + ĝ_22(v_F) β_F,
// so H is steered with relative degree one by (u1, δ). Asking Ḣ = Ṡ + k (S − H), with
// Ṡ ≈ (v_L + s ω_L) t_L (steady leader, ṡ neglected), gives
//   u1 = ((Ṡ + k(S − H))·t_F − v_F)/t_s,  θ̇_des = (Ṡ + k(S − H))·n_F / d,
//   δ = (θ̇_des − ω_F − f̂_2 − ĝ_22 β_F)/ĝ_21.
// The internal dynamics (heading behind the look-ahead point; ω, β with the course rate fixed)
// are stable for v_F > 0: with λ2 = θ1 = 0 the (ω, β) part has s² − (λ1/v)s − λ3θ2/θ3 = 0.
struct FeedbackLinearisation {
  LateralModelEstimate model;  // the "estimated parameters"
  double gain_per_s = 0.5;     // k
};

// Result of one controller evaluation.
struct ControlOutput {
  bool ok = false;                      // false: non-finite input, or ĝ_l singular; u is then zero
  FollowInput u = FollowInput::Zero();  // applied u = û_d + u_e
  FollowInput u_d = FollowInput::Zero();  // feedforward [0, û_2,d]
  FollowInput u_e = FollowInput::Zero();  // feedback α(χ_L, e)
  double desired_slip_rad = 0.0;          // β̂_F,d of (61)
  ErrorState e = ErrorState::Zero();
  LookAhead geometry;
};

class FollowerController {
 public:
  FollowerController(const LateralModelEstimate& feedforward, const SpacingPolicy& spacing,
                     const FeedbackLinearisation& initial);
  FollowerController(const LateralModelEstimate& feedforward, const SpacingPolicy& spacing,
                     const PolicyWeights& learned);

  // u for the leader (V2V) and the follower's own state. RT-safe.
  ControlOutput compute(const LeaderState& leader, const VehicleState& follower) const;

  // α evaluated at a state (used to record α_1 during phase-two collection). RT-safe.
  FollowInput feedback(const LeaderState& leader, const VehicleState& follower, const ErrorState& e,
                       const LookAhead& geometry, const FollowInput& u_d) const;

  // Adds the leader's broadcast acceleration to u_1,d. Off by default: (37)–(38) assume
  // b_L = 0 and give u_1,d = 0; with a fast-varying leader speed (Fig. 28's 10 + 10 sin 2t peaks
  // at 20 m/s²) the feedback alone lags by several m/s.
  void set_leader_accel_feedforward(bool on) { accel_feedforward_ = on; }
  bool leader_accel_feedforward() const { return accel_feedforward_; }

  bool learned() const { return learned_; }
  const PolicyWeights& weights() const { return mu_; }
  const LateralModelEstimate& feedforward_model() const { return feedforward_; }
  const SpacingPolicy& spacing() const { return spacing_; }

 private:
  LateralModelEstimate feedforward_;
  SpacingPolicy spacing_;
  FeedbackLinearisation initial_;
  PolicyWeights mu_ = PolicyWeights::Zero();
  bool learned_ = false;
  bool accel_feedforward_ = false;
};

// The feedback-linearising input u (not u − û_d) for the initial controller. RT-safe.
FollowInput feedback_linearisation_input(const FeedbackLinearisation& fl,
                                         const SpacingPolicy& spacing, const LeaderState& leader,
                                         const VehicleState& follower, const LookAhead& geometry);

}  // namespace adpilot::follow
