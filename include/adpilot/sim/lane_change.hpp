// The report's full-state lane-change experiment (§2.2.4, Figs. 7 and 9) in simulation: drive
// the simulated car for `learning_steps` steps with u = −K0·x + η, learn K with Algorithm 2,
// then run the lane change from the same start once with K0 and once with the learned K, and
// compare both with the model-based optimum K* of the simulated car.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::sim {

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

}  // namespace adpilot::sim
