// One hardware-in-the-loop simulation run of the daemon (`adpilotd --sim`, the integration
// tests, tools/run-demo): LCM + telemetry thread, the SimBridge (simulated car, pty Marvelmind,
// mock PCA9685, scripted neighbours), the unchanged Daemon loop, and a report that puts the
// learned gains beside the simulated car's model-based optimum K*.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/sim/bridge.hpp"

namespace adpilot::sim {

struct SimRunOptions {
  std::uint64_t max_ticks = 0;   // 0: until sim.duration_s
  double realtime_factor = 0.0;  // 0 = as fast as possible, 1 = wall-clock speed
  std::string lcm_url;           // empty: telemetry.url of the configuration
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const std::string&)> log;  // event lines as they happen (also kept)
  // Called on the loop thread after every tick's outputs were written.
  std::function<void(const runtime::Daemon&, SimBridge&)> on_tick;
  // Called on the loop thread when a tick's work begins (with on_tick it brackets the loop's
  // own work, e.g. for counting heap allocations).
  std::function<void(const runtime::Daemon&, SimBridge&)> on_tick_begin;
  std::string csv_path;  // per-tick trajectory CSV (tools/plot_daemon_sim.py); empty: none
};

// One speed bin of the gain schedule after the run.
struct SimBinReport {
  int bin = 0;
  bool learned = false;  // a gain was accepted in this run or loaded
  int attempts = 0;
  std::string outcome;     // the learner's last message
  double speed_mps = 0.0;  // the simulated car's speed when it learned (or the bin's)
  // In use, and the model-based optimum: K and K* on x, or with output feedback K̃ and
  // K̃* = K*·Θ on z (K* for the cost CᵀQ_yC, Θ of eq. (25) at the learning speed).
  control::ScheduleGain k = control::ScheduleGain::Zero(1, 4);
  control::ScheduleGain k_star = control::ScheduleGain::Zero(1, 4);
  control::ScheduleGain k0 =
      control::ScheduleGain::Zero(1, 4);  // the bin's initial gain (K0 or K̃0)
  double relative_error = 0.0;            // ‖K − K*‖ / ‖K*‖
  // Infinite-horizon cost of eq. (7) from one lane width off the centre line, x0ᵀP(K)x0 on the
  // simulated car's model (inf when K does not stabilise it); with output feedback the cost of
  // u = −K̃z on the z closed loop from the car at rest one lane width off (same x0).
  double j_k0 = 0.0, j_k = 0.0, j_star = 0.0;
};

struct SimRunResult {
  runtime::DaemonResult daemon;
  std::vector<std::string> log;  // the decision / fault log, in order
  std::vector<SimBinReport> bins;
  std::string learning_source;  // what the learner was fed
  int start_lane = 0, final_target_lane = 0, final_lane = -1;
  bool change_completed = false;     // reached follow (DECISION_DONE)
  bool aborted = false;              // some tick was in abort
  bool emergency_stopped = false;    // the depth rule stopped the car
  std::uint64_t depth_requests = 0;  // changes the depth rule asked for
  std::uint64_t change_ticks = 0;    // ticks spent in change lane
  // Σ xᵀQx + uᵀRu over the change-lane ticks (the measured J of eq. (7), true states).
  double j_change = 0.0;
  // Lane keeping: the true x1 over the engaged keep-lane ticks (learning included), and the age
  // of the newest fix at each tick (pose.fix_age_us; runtime.tick_sync says how ticks are placed).
  std::uint64_t keep_lane_ticks = 0;
  double keep_lane_rms_x1_m = 0.0;
  double fix_age_mean_ms = 0.0, fix_age_max_ms = 0.0;
  bool tick_sync_fix = false;
  // Platoon mode: ticks following the leader, the smallest and the last distance to it (between
  // reference points, from the simulated truth) against the spacing d of eq. (39), and any fault.
  std::uint64_t platoon_ticks = 0;
  std::uint64_t platoon_fault_ticks = 0;
  double platoon_min_distance_m = 0.0;
  double platoon_final_distance_m = 0.0, platoon_final_spacing_m = 0.0;
  double platoon_final_lateral_m = 0.0;  // true offset from the leader's lane centre
  double platoon_final_speed_mps = 0.0;  // simulated car
  double sim_time_s = 0.0;
  double final_steering_pulse_us = 0.0, final_throttle_pulse_us = 0.0;  // mock PCA9685
  SimCounters sim;
  runtime::DaemonCounters counters;
  adpilot::health_t health{};
};

// Runs the simulation. Throws what the set-up throws (configuration without `sim:`, pty, LCM
// URL); the run itself reports through the result.
SimRunResult run_simulation(const runtime::DaemonConfig& config, const SimRunOptions& options);

// The model-based optimum K* (Algorithm 1 from K0) of the configured car at `speed_mps`, and
// the infinite-horizon cost from x0 = [lane width, 0, 0, 0]. Throws std::invalid_argument when K0
// does not stabilise that model.
Eigen::Matrix<double, 1, 4> model_optimal_gain(const runtime::DaemonConfig& config,
                                               double speed_mps);
double model_cost_from_lane_offset(const runtime::DaemonConfig& config, double speed_mps,
                                   const Eigen::Matrix<double, 1, 4>& k);
// Output feedback: K̃* = K*Θ (K* of the cost CᵀQ_yC) and the cost of u = −K̃z from the car
// at rest one lane width off (z0 = [0, 0, w, 0, w, 0]); inf when K̃ does not stabilise.
Eigen::Matrix<double, 1, 6> model_optimal_output_gain(const runtime::DaemonConfig& config,
                                                      double speed_mps);
double model_output_cost_from_lane_offset(const runtime::DaemonConfig& config, double speed_mps,
                                          const Eigen::Matrix<double, 1, 6>& k);

// A readable multi-line summary (learned K beside K*, J, the decision log).
std::string format_summary(const SimRunResult& result);

}  // namespace adpilot::sim
