// Closed-loop car-following simulator for the report's §2.5: the follower is the CommonRoad
// single-track model (vehicle set 1) with the steering angle as input, the leader drives a Path
// kinematically; Algorithm 6's data collection (phase one with u_exp,1, phase two with
// û_d + α_1 + ψ, eq. (77)), single-follower and platoon runs with the cost J and the string-
// stability norms (79)–(80), and friction changes with re-learning. Offline code: it allocates
// (traces, data), but the controller it calls is the RT-safe one of controller.hpp.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "adpilot/follow/controller.hpp"
#include "adpilot/follow/path.hpp"
#include "adpilot/model/single_track.hpp"

namespace adpilot::experiments {

struct PlantOptions {
  model::SingleTrackParams params = model::vehicle_parameters_1();
  // CommonRoad's acceleration constraint (a ≤ a_max·v_switch/v) and |δ| ≤ 0.91 rad. Off by
  // default: the report's reduced model (34) has no limits, and its own exploration (77)
  // (u1 up to ~8 m/s² RMS) would be clipped one-sidedly at 2.7 m/s² above 20 m/s.
  bool input_limits = false;
  // Load transfer (u1·h in the axle loads, h = h_s) as the package computes it. Off by default:
  // the report's model (34) has constant λ_i, θ_i, i.e. the ST model with u1·h = 0 (Appendix A,
  // docs/notes-carfollow.md §1.2), and Φ_f, Φ_g span exactly that model. With it on, the
  // exploration's u1 changes the front axle load by up to ~30 % and the phase-one fit is biased
  // (measured with the default training: û_2,d 3 % low, β̂_d 14 % high at 20 m/s, r = 51.6 m).
  bool load_transfer = false;
  double friction_scale = 1.0;  // μ = scale·μ_vehicle1 (Fig. 29's "0.9 × 1.04")
};

// The follower plant: the ST model with x3 := δ (the report's u2 is the steering angle) and
// u1 = a; the full ST right-hand side, i.e. with load transfer and the low-speed switch.
class FollowerPlant {
 public:
  FollowerPlant(const PlantOptions& options, const follow::VehicleState& initial);
  void set_friction_scale(double scale);
  // Holds u over dt; RK4 with enough substeps for the stiffness (|λ1| + |θ2|)/|v| at low speed.
  void step(const follow::FollowInput& u, double dt_s);
  follow::VehicleState state() const;
  // u after the optional limits (what the car actually got).
  follow::FollowInput applied(const follow::FollowInput& u) const;

 private:
  PlantOptions options_;
  model::SingleTrackParams params_;
  model::SingleTrackState x_;
};

// v_L(t) = mean + amplitude·sin(ω t) (Fig. 28: 10 + 10 sin 2t), with a and travelled distance.
struct SpeedProfile {
  double mean_mps = 20.0;
  double amplitude_mps = 0.0;
  double angular_frequency_radps = 0.0;
  double speed(double t_s) const;
  double accel(double t_s) const;
  double distance(double t_s) const;
};

class LeaderTrack {
 public:
  LeaderTrack(follow::Path path, SpeedProfile speed, double start_s_m = 0.0);
  // Kinematic leader on the path: φ = tangent, ω = v κ, β = 0.
  follow::LeaderState at(double t_s) const;
  const follow::Path& path() const { return path_; }

 private:
  follow::Path path_;
  SpeedProfile speed_;
  double start_s_m_;
};

// Eq. (77): [u(t)]_j = c_j Σ_{l=1..N} sin(w_{j,l} t), w_{j,l} ~ U[−w_max, w_max], from a seeded
// SplitMix64 (math/random.hpp), so runs are identical on every platform.
class SumOfSines {
 public:
  SumOfSines(const Eigen::Vector2d& amplitude, int terms, double max_frequency_radps,
             std::uint64_t seed);
  follow::FollowInput operator()(double t_s) const;

 private:
  Eigen::Vector2d amplitude_;
  std::vector<double> w_[2];
};

// A table of samples for --csv and the plot script.
struct Trace {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  int every_steps = 10;  // one row per this many simulation steps
};

struct TrainingOptions {
  double radius_m = 100.0;  // data collection on a circle of r = 100 m at 20 m/s (§2.5.1)
  double leader_speed_mps = 20.0;
  double lane_offset_m = 3.2;  // the follower starts one lane further in
  // The follower's speed at the start (<= 0: the leader's). A different start speed spreads the
  // phase-two data over speeds, which separates e_4 from e_4/(v_L − e_4) in Φ_α.
  double follower_initial_speed_mps = 10.0;
  double phase_one_s = 0.5;
  double phase_two_s = 10.0;
  double interval_s = 0.01;                         // t_{k+1} − t_k = t_{p+1} − t_p
  double step_s = 0.001;                            // simulation step (control held over it)
  Eigen::Vector2d phase_one_amplitude{0.1, 0.001};  // c1, c2
  Eigen::Vector2d phase_two_amplitude{0.5, 0.02};   // m1, m2
  int sine_terms = 500;
  double max_frequency_radps = 250.0;
  std::uint64_t seed = 2024;
  double initial_gain_per_s = 0.5;         // k of the feedback-linearising α_1
  double phase_one_svd_threshold = 1e-10;  // FeedforwardLearner::solve()
  follow::SpacingPolicy spacing;
  PlantOptions plant;
  // Re-learning on a running car (collect_on_the_fly) only. What drives the car in phase two
  // (the learning is off-policy, (66), so this only changes the excitation):
  //  running   – the running controller (old û_d) + ψ;
  //  line12    – Alg. 6 line 12 with α_1 = the running policy: new û_d + α_1 + ψ;
  //  feedback_linearisation – Alg. 6 line 12 with the report's initial controller (§2.5.1):
  //              new û_d + the feedback linearisation with the new estimates + ψ.
  enum class Behaviour { running, line12, feedback_linearisation };
  Behaviour on_the_fly_behaviour = Behaviour::running;
  // Re-learning: α_1 of policy iteration is the running learned policy (warm start) when true,
  // else the feedback linearisation with the new estimates.
  bool on_the_fly_warm_start = true;
};

// The on-the-fly settings run_friction is meant to get (`adpilot follow --scenario friction`):
// Algorithm 6 phase two as the report states it, with α_1 the feedback linearisation with the
// new estimates and k = 2 1/s (§2.5.1's kind of α_1): the car is driven by û_d + α_1 + ψ
// (line 12) with ψ at half the training amplitude (m = 0.25, 0.01), and policy iteration starts
// from that α_1 (no warm start); phase one and the rest as `training`. Why (measured, seeds 1, 3,
// 7, 2024, 42, three changes each): the running learned controller holds |e3| ≈ 0.007 rad, and
// its data do not determine μ (6 of 15 changes re-learned and kept; no convergence in 100
// iterations, or candidates that leave the lane within 2 s). Larger or lower-frequency ψ (×2, ×3;
// w_max 10 or 25 rad/s), other SVD thresholds, 400 iterations, or line 12 with the learned policy
// as α_1 (4 of 9 on seeds 1, 3, 7) do not fix that. A feedback linearisation lets ψ move the car,
// which excites Φ_V and Φ_α: Θ_1 gets rank 218–226 of 226 with the projected solve's 1e-10
// threshold (the running controller's data: 203–204) and 226 with the report's test (73). Its
// gain trades excitation against the excursion: k = 0.5 (the training's) re-learns the 15
// changes but leaves the car up to 3.9 m off the lane when the collection ends, k = 2 at most
// 1.75 m, k = 4 1.2 m with the rank down to 219; full ψ doubles the excursion. Starting the
// iteration from the running policy instead converges to the same controllers in fewer
// iterations (4–11 instead of 12–14) but not at all when the running policy is poor (seed 11,
// steady |z| 1.15 m; seed 100 at the first change). With these settings all 33 changes of
// seeds 1, 3, 5, 7, 9, 11, 17, 42, 100, 123, 2024 are re-learned (converged, kept).
TrainingOptions relearning_options(const TrainingOptions& training);

// Empty when the options are usable, else a message naming the bad field.
std::string validate(const TrainingOptions& o);

struct TrainingData {
  bool ok = false;
  std::string message;
  follow::FeedforwardFit feedforward;
  follow::FeedbackLinearisation initial;
  follow::PolicyIterationData policy_data{1};
  double end_time_s = 0.0;
};

// Algorithm 6 lines 1–12 on a fresh circle run (the follower starts lane_offset_m inside the
// leader's lane at the desired spacing): phase one with u_exp,1 alone, then phase two with
// û_d + α_1 + ψ. The learning itself is learn_policy(data.policy_data, ...).
TrainingData collect_training_data(const TrainingOptions& o, Trace* trace = nullptr);

// The same collection on a running car (re-learning): `behaviour` keeps driving during both
// phases with the exploration added; û_d comes from the new phase-one fit, and α_1 is the
// behaviour's learned policy (or, if it is not a learned one, the feedback linearisation with
// the new estimates).
TrainingData collect_on_the_fly(const TrainingOptions& o, const LeaderTrack& leader,
                                FollowerPlant& plant, double* t_s,
                                const follow::FollowerController& behaviour,
                                Trace* trace = nullptr);

// Per-follower figures of one closed-loop run.
struct FollowerMetrics {
  double cost = 0.0;           // J = ∫ eᵀQe + u_eᵀRu_e dt over the run
  double z_norm_report = 0.0;  // eq. (80) as printed: ∫ √(zᵀz) dt
  double z_norm_l2 = 0.0;      // the ℓ2 norm √(∫ zᵀz dt)
  double input_energy = 0.0;   // ∫ u_eᵀ u_e dt
  double max_abs_z = 0.0;      // max_t |z|
  follow::ErrorState final_error = follow::ErrorState::Zero();
  follow::ErrorState max_abs_error = follow::ErrorState::Zero();
};

struct RunOptions {
  double duration_s = 10.0;
  double step_s = 0.0005;  // high-Q policies need < 1 ms (sampled-data stability)
  int followers = 1;
  double lane_offset_m = 3.2;  // the platoon starts one lane further in (left of the heading)
  PlantOptions plant;
  follow::Matrix6d q = 10.0 * follow::Matrix6d::Identity();
  Eigen::Matrix2d r = Eigen::Matrix2d::Identity();
  // Friction changes (time, scale) applied during the run (sorted by time).
  std::vector<std::pair<double, double>> friction_schedule;
  // run_friction: a re-learned controller is on trial for the rest of its segment; when |z|
  // exceeds revert_z_m plus its value when the controller took over, or |e3| exceeds
  // revert_e3_rad plus its value then (or the controller fails), the previous controller is
  // restored. Relative to the take-over state because the collection (relearning_options) can
  // leave the car metres off the lane: a stabilising controller may start far out but must not
  // carry the car further out.
  double revert_z_m = 1.5;
  double revert_e3_rad = 0.2;
};

struct RunResult {
  bool ok = false;
  std::string message;
  std::vector<FollowerMetrics> followers;
};

// A platoon of `followers` identical cars behind the leader, each following its predecessor's
// broadcast state (V2V) with `controller`; follower 1 starts lane_offset_m to the left of its
// equilibrium point, every other one at the equilibrium behind its predecessor (so only the
// first one starts with an error: the disturbance whose propagation (79) measures).
// The predecessor's curvature is the one it was given (the leader's path curvature).
RunResult run_platoon(const LeaderTrack& leader, const follow::FollowerController& controller,
                      const RunOptions& o, Trace* trace = nullptr);

struct FrictionSegment {
  double start_s = 0.0, end_s = 0.0, friction_scale = 1.0;
  double relearned_at_s = -1.0;  // < 0: no update in this segment
  double reverted_at_s = -1.0;   // >= 0: the re-learned controller failed its trial
  double trial_limit_z_m = 0.0;  // the trial's limits (RunOptions::revert_z_m)
  double trial_limit_e3_rad = 0.0;
  FollowerMetrics after_update;           // over [relearned_at_s, end_s]
  FollowerMetrics same_window_no_update;  // the fixed controller over the same window
  // The fixed (initial, never re-learned) controller over the same window from the *same*
  // state as after_update: a copy of the re-learning car taken when its data collection ended,
  // so the exploration's after-effects are the same for both and only the controller differs.
  FollowerMetrics same_start_fixed;
  int iterations = 0;
  bool converged = false;
  int rank = 0, unknowns = 0;            // PolicyIterationResult of the re-learning
  int value_rank = -1, policy_rank = 0;  // (value_svd_threshold > 0 only)
  double condition = 0.0, policy_condition = 0.0;
  std::string relearn_message;  // why the controller was kept (empty when it was replaced)
};

struct FrictionResult {
  bool ok = false;
  std::string message;
  std::vector<FrictionSegment> segments;
};

// Fig. 29: circle, constant leader speed, friction changes; at each change Algorithm 6 is run
// (the report: "after the leading vehicle travels on the modified road conditions for 10
// seconds, the data is collected, and the controller is updated using Algorithm 6")
// again on the next phase_one_s + phase_two_s of driving (collect_on_the_fly with `training`;
// pass relearning_options(...) for the robust setting) and the controller is replaced — only if
// the least squares passed its rank test and the iteration converged; otherwise the running
// controller is kept and relearn_message says why. The replaced one is on trial (RunOptions).
// With Behaviour::running the data leave a dozen Φ_V directions unexcited, so `pi` needs
// value_svd_threshold > 0 (and policy_svd_threshold > 0) for the update to happen: with the
// report's full-rank test (73) on all of Θ_i the rank is 224–225 of 226. With
// relearning_options (73) holds (rank 226 of 226 on seeds 1, 3, 7, 2024, 42) and the report's
// plain solve gives the same controllers as the projected one (J equal to 3 digits).
// Measured (Q = 10 I6, thresholds 1e-10 / 1e-6): with Behaviour::running only seeds 2024 and 42
// of {1, 3, 7, 2024, 42} re-learn every change (1, 3, 7: no convergence or reverted, 8 of 9);
// larger or lower-frequency ψ (×3, w_max 10 or 25 rad/s), other SVD thresholds or 400
// iterations do not fix that. relearning_options re-learns all of them (see there).
// A second car keeps the initial controller throughout; a third one, copied from the first when
// its collection ends, drives the rest of the segment with the initial controller too
// (same_start_fixed).
FrictionResult run_friction(const LeaderTrack& leader, const follow::FollowerController& initial,
                            const TrainingOptions& training,
                            const follow::PolicyIterationOptions& pi, const RunOptions& o,
                            Trace* trace = nullptr);

}  // namespace adpilot::experiments
