// The gain from one raw learning window:
//
//  1. Identify the lateral model of eqs. (1)–(2) by output-error fitting (output_error.hpp).
//  2. Model-free part, the learning step proper: the report's Algorithm 2
//     (adp::StateFeedbackLearner<4, 1>, eqs. (12)–(17)) run on the window's states. The states
//     come from a fixed-interval Rauch–Tung–Striebel smoother that uses the *identified* model
//     (exact ZOH between consecutive events: u rows, fixes, gyro samples, each at its own time)
//     with the applied u, sampled on the control grid (the u rows' times). The smoother is what
//     makes Algorithm 2 usable here: on the car's ±2 cm fixes, states from a kinematic filter are
//     30–300× too noisy for the regression (16) (design note "learning on the car").
//  3. Model-based cross-check: Algorithm 1 (Hewer's policy iteration, math::policy_iteration) on
//     the identified model A_id, B_id (exact ZOH at t_s). The two must agree to
//     agreement_tolerance (relative, ‖K − K_model‖/‖K_model‖), else the gain is refused.
//  4. Stability with margin: ρ(A_id − B_id·K) ≤ max_closed_loop_rho, else refused. P ≻ 0 alone
//     is not a stability test.
// With the steering servo's lag in the fit ("tau"), steps 2–4 run on the 5-state model with the
// road wheel's angle δ (WindowLearningResult::servo says how the 4-entry gain follows).
// Both iterations start from K0 when it stabilises the identified model, else from the gain of
// the Riccati difference equation (value iteration, which needs no stabilising start).
//
// Pure computation, allocates (vectors over the window): run it on a helper thread or offline
// (`adpilot learn --raw`), never in the control loop.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/ident/output_error.hpp"
#include "adpilot/ident/raw_window.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::ident {

struct WindowLearningConfig {
  model::LateralParams nominal;  // the configured car; sample_time_s = control period t_s
  OutputErrorOptions ident;
  Eigen::Matrix4d q = Eigen::Matrix4d::Identity();  // cost (7)
  double r = 1.0;
  Eigen::RowVector4d k0 = Eigen::RowVector4d::Zero();  // the gain the window was driven with
  adp::LearnerOptions learner;
  // RTS smoother process noise relative to the fixes' variance: white noise on every state,
  // Q_d = q·σ_fix²·(Δt/t_s)·I, so over one control period q·σ_fix² (the default 2e-10 at 2 cm
  // fixes and t_s = 0.083 s: 0.96e-12 units²/s). The identified model is trusted: with q → 0 the
  // smoothed states are the model's own trajectory from the fitted x0 and Algorithm 2 returns
  // Algorithm 1's K (measured on the default car, 100 samples, in the absolute form q·Δt
  // this replaced: relative difference ~1e-11 at 0, ~1e-6 at 1e-12, ~2e-4 at 1e-10, ~1e-2 at
  // 1e-8 units²/s — the regression (16) amplifies any state noise). Relative because what keeps
  // the states consistent with the model is process against measurement noise: the absolute
  // 1e-12 was refused below σ_fix = 3e-5 m (algorithms disagree; the 5-state model below 1e-4 m),
  // i.e. better sensors made the car refuse to learn.
  double smoother_process_noise = 2e-10;
  double smoother_initial_std = 1.0;   // prior σ on each state at the window start (diffuse)
  double agreement_tolerance = 1e-3;   // Algorithm 2 vs Algorithm 1, relative
  double max_closed_loop_rho = 0.995;  // stability margin of the accepted gain
  // A window with a control interval (between consecutive u rows) further than this fraction
  // from t_s — fix-synchronous ticks (runtime.tick_sync: fix) or a missed tick — is resampled
  // for Algorithm 2, which assumes one fixed t_s (see `resampled`).
  double max_interval_deviation = 0.25;
  // With "tau" in the fit the parameters' own standard errors do not decide: the servo's lag and
  // the tyres' (m·V/(2(C_f + C_r)), 43 ms on the default car) are two first-order lags of about
  // the same length, which the data tell apart poorly (c/τ is well determined, c and τ alone
  // within ±20–100 % from 100 samples), while the gain hardly moves along that ridge (c and τ
  // both 20 % low: 2.3 % in K). What must be determined is the gain: its spread over the
  // parameters' 1σ ellipsoid, max over the 2p points log θ̂ ± √λ_i·v_i of Cov(log θ) = VΛVᵀ of
  // ‖K(θ) − K‖/‖K‖, must not exceed this (refused as not_identifiable).
  double max_gain_spread = 0.05;
};

// Empty when valid, else the first bad field and its allowed range.
std::string validate(const WindowLearningConfig& c);

enum class WindowLearningStatus {
  kAccepted,
  kBadConfig,              // configuration or window unusable
  kIdentificationRefused,  // see ident.status / ident.message
  kModelBasedFailed,       // no stabilising start, or Algorithm 1 failed on the identified model
  kLearnerRefused,         // Algorithm 2 refused (rank (17), P_j not ≻ 0, not converged)
  kDisagree,               // Algorithm 2 and Algorithm 1 differ by more than the tolerance
  kClosedLoopMargin,       // ρ(A_id − B_id K) > max_closed_loop_rho
};

struct WindowLearningResult {
  WindowLearningStatus status = WindowLearningStatus::kBadConfig;
  std::string message;  // why, when not accepted
  OutputErrorResult ident;
  model::LateralModel identified{};  // A_id, B_id: exact ZOH at t_s and the window's speed
  bool k0_stabilises_identified = false;
  Eigen::RowVector4d k_initial = Eigen::RowVector4d::Zero();  // where both iterations started
  Eigen::RowVector4d k = Eigen::RowVector4d::Zero();          // Algorithm 2 (the learned gain)
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();                // its P
  Eigen::RowVector4d k_model = Eigen::RowVector4d::Zero();    // Algorithm 1 on (A_id, B_id)
  Eigen::Matrix4d p_model = Eigen::Matrix4d::Zero();
  double relative_disagreement = 0.0;  // ‖K − K_model‖/‖K_model‖
  double rho_closed_loop = 0.0;        // ρ(A_id − B_id K)
  int samples = 0;                     // Algorithm 2 transitions
  // The window's intervals were not all t_s (max_interval_deviation): Algorithm 2 learned from
  // one transition of exactly t_s from each u row held at least t_s (the smoothed states at the
  // row's time and t_s later), none from the shorter holds.
  bool resampled = false;
  int learner_iterations = 0;
  int model_iterations = 0;
  std::vector<double> grid_times;                // u rows' times then t_end, or (resampled) the
                                                 // transitions' ends
  std::vector<Eigen::Vector4d> smoothed_states;  // RTS-smoothed x at grid_times
  // With the steering servo in the identified model (ident.has_servo(), fit "tau"): steps 2–4
  // on z = (x, δ), model::ServoLateralModel. Algorithm 2 (StateFeedbackLearner<5, 1>) on the
  // smoother's z and Algorithm 1 on (F, G) give the LQR gain of z, which needs δ; the car feeds
  // back x only, so k is the best 4-entry gain on the identified (F, G)
  // (math::best_partial_state_gain: least J over the unit initial states, δ at rest), p the
  // leading 4×4 block of its closed loop's value, k_model = k, and rho_closed_loop
  // ρ(F − G·[K 0]). relative_disagreement compares the two 5-entry gains.
  bool servo = false;
  Eigen::Matrix<double, 5, 5> servo_f = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> servo_g = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::Matrix<double, 1, 5> k_servo = Eigen::Matrix<double, 1, 5>::Zero();        // Alg. 2
  Eigen::Matrix<double, 1, 5> k_servo_model = Eigen::Matrix<double, 1, 5>::Zero();  // Alg. 1
  double partial_cost = 0.0;  // J(k) on (F, G)
  int partial_iterations = 0;
  double gain_spread = 0.0;  // ‖K(θ) − K‖/‖K‖ at the worst 1σ point (max_gain_spread)
  // With "tau" in the fit: why the model with the servo was not used — its identification was
  // refused with τ below t_s/10 or on its lower bound (servo_time_constant_s / bound_factor): a
  // servo too fast for the window to see — the result being the fit without "tau"; empty when the
  // servo's model was used or not asked for. Other refusals with "tau" stay refusals.
  std::string servo_dropped;
  bool ok() const { return status == WindowLearningStatus::kAccepted; }
  // "accepted" or the refusal reason: the identification's reason (not_converged,
  // not_identifiable, model_does_not_fit, bad_window) or bad_config, model_based_failed,
  // learner_refused, algorithms_disagree, closed_loop_margin.
  std::string reason() const;
};

const char* to_string(WindowLearningStatus s);

// Fixed-interval RTS smoother with the continuous model (ac, bc) over the prepared window: exact
// ZOH between consecutive events, u held from each u row, fixes (x1) and gyro (x4) as scalar
// updates with σ_fix, σ_gyro. Returns the smoothed states at the u rows' times and at t_end.
std::vector<Eigen::Vector4d> rts_smooth(const WindowData& d, const Eigen::Matrix4d& ac,
                                        const Eigen::Vector4d& bc, const Eigen::Vector4d& x0,
                                        double initial_std, double process_noise,
                                        double sigma_fix_m, double sigma_gyro_radps);

WindowLearningResult learn_from_window(const RawWindow& w, const WindowLearningConfig& c);

}  // namespace adpilot::ident
