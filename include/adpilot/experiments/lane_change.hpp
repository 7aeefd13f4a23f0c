// The report's full-state lane-change experiment (§2.2.4, Figs. 7 and 9) in simulation: drive
// the simulated car for `learning_steps` steps with u = −K0·x + η, learn K with Algorithm 2,
// then run the lane change from the same start once with K0 and once with the learned K, and
// compare both with the model-based optimum K* of the simulated car. The output-feedback variant
// (§2.3.4, Fig. 14) does the same from inputs and outputs only, with Algorithm 4.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/adp/output_feedback_learner.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::experiments {

using LaneGain = Eigen::Matrix<double, 1, 4>;

struct LaneChangeConfig {
  model::LateralParams car;
  model::Discretisation discretisation = model::Discretisation::kZeroOrderHold;
  double lane_width_m = 0.3;       // start at x1 = lane width: one lane from the target centre
  LaneGain k0 = LaneGain::Zero();  // initial stabilising gain
  Eigen::Vector4d q_diag = Eigen::Vector4d::Ones();
  double r = 1.0;
  int learning_steps = 100;
  int test_steps = 200;
  adp::ExplorationConfig exploration;
  adp::LearnerOptions learner;
  double measurement_noise_std = 0.0;  // added to the states the learner sees
  std::uint64_t noise_seed = 7;
};

struct Trajectory {
  std::vector<Eigen::Vector4d> x;  // x_0 … x_steps
  std::vector<double> u;           // u_0 … u_{steps−1} (rad)
};

struct LaneChangeResult {
  LaneGain k0, k_learned, k_star;
  double relative_error = 0.0;  // ‖K − K*‖/‖K*‖
  adp::LearnStatus status = adp::LearnStatus::kInsufficientExcitation;
  std::string message;
  int iterations = 0;
  bool converged = false;
  adp::RankReport rank;
  double spectral_radius_k0 = 0.0, spectral_radius_learned = 0.0;
  double cost_k0 = 0.0, cost_learned = 0.0;  // J of eq. (7) over the test run
  // J of eq. (7) over an infinite horizon from the same start, x0ᵀP(K)x0 with P(K) from the
  // Lyapunov equation (10) of the simulated car.
  double cost_infinite_k0 = 0.0, cost_infinite_learned = 0.0, cost_infinite_star = 0.0;
  Trajectory training, test_k0, test_learned;
};

// Empty when valid, else a message naming the first offending field and its allowed range.
std::string validate(const LaneChangeConfig& config);

// Runs the experiment. Throws std::invalid_argument when the config is invalid or K0 does not
// stabilise the simulated car. A failed learning step is reported in the result, not thrown.
LaneChangeResult run_lane_change(const LaneChangeConfig& config);

// ---- Output feedback (Algorithm 4): y = (lateral displacement x1, orientation error x3), N = 2.

using OutputFeedbackLearner = adp::OutputFeedbackLearner<1, 2, 2>;
// K̃ on z_k = [u_{k−1}, u_{k−2}, y1_{k−1}, y2_{k−1}, y1_{k−2}, y2_{k−2}] (eq. (25)); u = −K̃z.
using OutputGain = OutputFeedbackLearner::Gain;

struct OutputFeedbackLaneChangeConfig {
  // Car, lane, exploration, learning/test steps, r and the learner's measurement noise (added to
  // the outputs it sees) come from here; its k0 is the full-state K0 used when k0 below is unset,
  // and its q_diag (on x) is not used.
  LaneChangeConfig base;
  Eigen::Vector2d q_y_diag = Eigen::Vector2d::Ones();  // Q on y of eq. (20)
  // K̃0 on z. Unset: K̃0 = K0·Θ from base.k0 and the simulated car's Θ of eq. (25), i.e. the
  // full-state K0 seen through the state reconstruction (the report's K̄0 does not stabilise
  // our default car: ρ = 1.27 for plant and controller together).
  std::optional<OutputGain> k0;
  adp::LearnerOptions learner = OutputFeedbackLearner::default_options();
};

struct OutputTrajectory {
  std::vector<Eigen::Vector4d> x;  // x_0 … x_steps (for plots; the controller never sees it)
  std::vector<Eigen::Vector2d> y;  // y_0 … y_{steps−1}
  std::vector<double> u;           // u_0 … u_{steps−1} (rad)
};

struct OutputFeedbackLaneChangeResult {
  OutputGain k0, k_learned;
  OutputGain k_star_theta;            // K*·Θ, the model-based answer on z
  LaneGain k_star;                    // K* on x for the cost yᵀQy + uᵀRu (Algorithm 3)
  Eigen::Matrix<double, 4, 6> theta;  // Θ of eq. (25) for the simulated car
  bool k0_from_state_gain = false;    // k0 was K0·Θ
  double relative_error = 0.0;        // ‖K̃ − K*Θ‖/‖K*Θ‖
  adp::LearnStatus status = adp::LearnStatus::kInsufficientExcitation;
  std::string message;
  int iterations = 0;
  bool converged = false;
  adp::RankReport rank;
  int samples = 0;  // transitions given to the learner
  // Spectral radius of plant and controller together (state [x; z]).
  double spectral_radius_k0 = 0.0, spectral_radius_learned = 0.0;
  // J of eq. (20) over the test run from the same start, with K̃0, the learned K̃ and K*Θ.
  double cost_k0 = 0.0, cost_learned = 0.0, cost_star = 0.0;
  OutputTrajectory training, test_k0, test_learned;
};

// Empty when valid, else a message naming the first offending field.
std::string validate(const OutputFeedbackLaneChangeConfig& config);

// Runs the output-feedback experiment: u = −K̃0·z + η for base.learning_steps steps, learn K̃,
// then test the lane change with K̃0 and with K̃. Before k = 0 the car drove straight at x0 with
// u = 0 (an equilibrium), which gives the controller its first z. Throws std::invalid_argument
// when the config is invalid or K̃0 does not stabilise the simulated car.
OutputFeedbackLaneChangeResult run_output_feedback_lane_change(
    const OutputFeedbackLaneChangeConfig& config);

}  // namespace adpilot::experiments
