// The learning study: the daemon's learning path on the car's own sensors (the same code:
// adpilotd --sim with the Marvelmind's noisy fixes and the gyro, the raw window, the
// identification, Algorithm 2 on the smoothed states, the model gate and the guarded trial), once
// per seed, each result checked against the simulated car itself: ‖K − K*‖/‖K*‖ with K* the
// simulated car's optimum at the speed it learned at, and ρ(A − BK) on the simulated car's model
// (> 1: the accepted gain destabilises it). `adpilot study learning` prints it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "adpilot/runtime/daemon_config.hpp"

namespace adpilot::experiments {

struct LearningStudyOptions {
  int seeds = 20;  // runs, seeds first_seed … first_seed + seeds − 1 (sim.seed)
  std::uint64_t first_seed = 1;
  int samples = 100;               // control.learning_samples
  double position_noise_m = 0.02;  // σ of the fixes (sim.position_noise_m)
  double gyro_noise_radps = 0.01;  // σ of the gyro (sim.gyro_noise_radps)
  // The simulator's realistic set (runtime::realistic): servo lag, Fiala tyres, gyro bias,
  // correlated fixes with dropouts and 50 ms latency, disturbances; its own sensor noise
  // (fixes 2 cm, gyro 0.002 rad/s) replaces the two above.
  bool realistic = false;
  // control.identify for the runs (ident::parse_fit_parameters); empty: the configuration's.
  std::string identify;
  // control.servo_time_constant_s for the runs (the model's servo lag; 0 = none); < 0: the
  // configuration's, or with `realistic` its car's (runtime::realistic::kServoTimeConstantS).
  double servo_time_constant_s = -1.0;
  std::string work_dir;  // each run's gain file and windows go to <work_dir>/seed-<n>/ (exists)
};

struct LearningStudyRun {
  std::uint64_t seed = 0;
  bool accepted = false;  // a gain was installed in bin 0 (model checks and trial passed)
  int attempts = 0;
  std::string outcome;     // the bin's last message
  double speed_mps = 0.0;  // the simulated car's speed when it learned
  double error = 0.0;      // ‖K − K*‖ / ‖K*‖ of the gain in use in bin 0
  // ρ(A − BK) on the simulated car's model at that speed; with the realistic set on the model
  // with the servo's lag as a fifth state (the linearisation of the realistic plant: Fiala tyres
  // are linear at small slip; the fixes' latency is not in it).
  double rho = 0.0;
  bool destabilising = false;  // accepted and ρ ≥ 1
  // Against the best 4-entry gain on that plant (best_gain(): K* itself without a servo lag):
  // ‖K − K_best‖/‖K_best‖, and the cost's excess J(K)/J(K_best) − 1 (closed_loop_cost()).
  double error_best = 0.0;
  double cost_excess = 0.0;
};

struct LearningStudyResult {
  std::vector<LearningStudyRun> runs;
  int accepted = 0, refused = 0, destabilising = 0;
  double median_error = 0.0, max_error = 0.0;              // over the accepted runs (0 when none)
  double median_error_best = 0.0, max_error_best = 0.0;    // the same against K_best
  double median_cost_excess = 0.0, max_cost_excess = 0.0;  // J(K)/J(K_best) − 1
};

// How the study judges a gain on the simulated car: its linear model at `speed_mps` (eqs.
// (1)–(2), exact ZOH at t_s) with, when the simulator's effects have one, the servo's lag as a
// fifth state (δ̇ = (u − δ)/τ; Fiala tyres are linear at small slip, so this is the realistic
// plant's linearisation). The cost of eq. (7) of u = −K·x summed over the unit initial states
// x0 = e1 … e4 with the servo at rest: trace of the closed loop's P over the four states, P from
// its Lyapunov equation; +inf when K does not stabilise the plant.
double closed_loop_cost(const runtime::DaemonConfig& c, double speed_mps,
                        const Eigen::RowVector4d& k);
// The 4-entry gain of least closed_loop_cost: Newton's method on central differences from K* of
// the linear model (without a servo lag K* itself: the LQR gain minimises P in the matrix sense,
// so every such trace). `iterations` (optional) gets Newton's steps.
Eigen::RowVector4d best_gain(const runtime::DaemonConfig& c, double speed_mps,
                             int* iterations = nullptr);

// Runs the study on `base` (a configuration with a `sim:` section, e.g. config/sim.yaml, whose
// scenario drives lane keeping in bin 0). Throws std::invalid_argument for options out of range.
LearningStudyResult run_learning_study(const runtime::DaemonConfig& base,
                                       const LearningStudyOptions& options);

// The median of the accepted runs' errors (the mean of the two middle ones for an even count).
double median_error(const std::vector<LearningStudyRun>& runs);

}  // namespace adpilot::experiments
