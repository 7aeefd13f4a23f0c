// What the controller is configured with (control::Config): the vehicle, the lanes, the lateral
// controller and its learner, the safety limits, the depth rules, the platoon mode, the
// estimator and the actuation. Plain values, no I/O: runtime's load_daemon_config() reads and
// validates them from the YAML file (every key's range is documented in config/adpilot.yaml) and
// runtime::control_config() hands this part of the daemon's configuration to the controller.
//
// The design quantities of a configuration are here too (bin_design_speed, Θ of eq. (25), K̃0):
// the controller, the configuration's describe() and the simulator's study all use them.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/adp/exploration.hpp"
#include "adpilot/adp/output_feedback_learner.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/control/gain_trial.hpp"
#include "adpilot/estimation/pose_filter.hpp"
#include "adpilot/follow/platoon.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/safety/fix_plausibility.hpp"
#include "adpilot/safety/manoeuvre.hpp"

namespace adpilot::control {

// lane: the straight track along the map's +X axis.
struct LaneConfig {
  double width_m = 0.3;           // the report's track: two lanes 0.3 m wide
  double length_m = 4.5;          // track length (the simulator's road is unbounded; informative)
  int count = 2;                  // lanes 0 (rightmost) .. count-1
  double lane0_centre_y_m = 0.0;  // map Y of lane 0's centre line; lane i at + i·width (left)
  double road_start_x_m = 0.0;    // map X where the along-road coordinate s is 0
  int start_lane = 0;             // the lane the car starts in
  estimation::LateralConvention convention = estimation::LateralConvention::kModelYLeft;
};

// A lane-change request from the configuration's schedule (one-tick event).
struct ScheduledRequest {
  double time_s = 0.0;  // after the loop started (or after learning finished, see `after`)
  safety::Request request = safety::Request::kChangeLeft;
  bool after_learning = false;  // time counts from the first accepted gain instead of the start
};

// control.output_feedback: the lane change from measured outputs only (report §2.3, Algorithm 4):
// y = (x1 lateral offset, x3 heading error), u = −K̃(speed)·z with z_k = [u_{k−1}, u_{k−2},
// y_{k−1}, y_{k−2}] (eq. (25), N = 2), the cost yᵀQ_y y + uᵀRu with Q_y = diag(q_diag(0),
// q_diag(2)). No velocity estimate (x2, x4) is used for control or learning.
struct OutputFeedbackConfig {
  static constexpr int kObservations = 2;  // N: the car's observability index with this y
  static constexpr int kGainSize = kObservations * (1 + 2);
  // K̃0 on z. Absent (has_k0 false): K0·Θ(v) per speed bin, Θ of eq. (25) on the nominal model
  // at the bin's design speed — the same control law as K0 where the model is right.
  bool has_k0 = false;
  Eigen::Matrix<double, 1, kGainSize> k0 = Eigen::Matrix<double, 1, kGainSize>::Zero();
  using Learner = adp::OutputFeedbackLearner<1, 2, kObservations>;
  adp::LearnerOptions learner = Learner::default_options();
};

// control: the lateral controller u = -K(speed)·x and the learner (Algorithm 2).
struct ControlConfig {
  // What the lane controller feeds back: the estimated state x (Algorithm 2) or only the
  // measured outputs through z (Algorithm 4, output_feedback).
  enum class Feedback { kState, kOutput } feedback = Feedback::kState;
  OutputFeedbackConfig output_feedback;
  double sample_time_s = 0.083;                                          // t_s; the loop period
  Eigen::Matrix<double, 1, 4> k0 = Eigen::Matrix<double, 1, 4>::Zero();  // must stabilise
  // Where K0 came from: written in the configuration (e.g. the report's Table 2), or `k0:
  // kinematic` — the LQR gain of the kinematic bicycle model at the cruise speed
  // (adp/initial_gain.hpp), a K0 with margin that needs only the wheelbase.
  enum class K0Source { kGiven, kKinematic } k0_source = K0Source::kGiven;
  Eigen::Vector4d q_diag = Eigen::Vector4d::Ones();
  double r = 1.0;
  int learning_samples = 100;   // transitions collected per speed bin before learning
  adp::LearnerOptions learner;  // epsilon, max_iterations
  adp::ExplorationConfig exploration;
  std::vector<double> speed_bin_edges_mps{0.0, 0.4, 1.0};  // gain schedule bins
  // An unlearned bin uses the nearest learned bin's gain (true) or K0 (false).
  bool fallback_to_nearest_learned = true;
  bool learn = true;  // collect, explore and learn at all
  // What a bin learns from once it has learning_samples transitions: its raw window (the
  // output-error identification of the cornering stiffness from the fixes, the gyro and the
  // applied steering, Algorithm 2 on the RTS-smoothed states of that model, cross-checked by
  // Algorithm 1; on a helper thread, ident/window_learning.hpp), or Algorithm 2 directly on the
  // estimator's states in the loop (the report's path; refused from ±2 cm fixes).
  enum class LearnFrom { kWindow, kStates } learn_from = LearnFrom::kWindow;
  double window_timeout_s = 10.0;  // no result from the helper within this: a refused attempt
  // The guarded trial every gain passes before it is accepted and saved (gain_trial.hpp).
  TrialConfig trial;
  double cruise_speed_mps = 0.3;                 // speed in driving type 1 (Table 1: |v| <= 0.3)
  double follow_speed_mps = 0.5;                 // speed in driving type 2 (Table 1: 0.5)
  double max_steering_rad = 0.5235987755982988;  // |u| clamp before actuation (30°)
};

// safety: the gap checker and manoeuvre, plus the daemon's failsafe limits.
struct SafetyConfig {
  safety::ManoeuvreConfig manoeuvre;  // gap (h, L, staleness), convergence, dwell
  std::int64_t position_stale_us =
      300'000;                   // no fix for this long → neutral (FAULT_POSITION_STALE)
  int overrun_streak_limit = 5;  // consecutive overruns → neutral (FAULT_OVERRUN_STREAK)
  int i2c_failure_limit = 3;     // consecutive failed PCA9685 writes → neutral + report
  // After a fault: hold neutral and wait for it to clear (and an ENGAGE), or exit non-zero so
  // systemd restarts the service.
  enum class OnFault { kHold, kExit } on_fault = OnFault::kHold;
  // Drive autonomously as soon as arming and the first fix are done. Off unless configured: a
  // car that boots (systemctl enable) waits for an operator's ENGAGE or the joystick's.
  bool engage_on_start = false;
  std::int64_t command_timeout_us = 0;  // 0 = none; else no operator heartbeat → neutral
  // Map bounds, reach between fixes, road edges (FAULT_IMPLAUSIBLE_POSITION).
  safety::PlausibilityConfig plausibility;
};

// depth: the depth-camera rules of the report's Figs. 16-17 (depth_t on ADPILOT_DEPTH): an
// obstacle ahead in the current lane with the left lane clear requests a change to the left; an
// obstacle ahead after the change (in the new lane) is an emergency stop (driving type 0,
// neutral, latched until an ENGAGE).
struct DepthConfig {
  bool enabled = false;
  double obstacle_centre_m = 1.0;     // centre < this: obstacle ahead; (0, 100] m
  double clear_left_m = 1.5;          // left > this: the left lane is clear; (0, 100] m
  double emergency_centre_m = 1.0;    // after a change, centre < this: emergency stop; (0, 100] m
  std::int64_t max_age_us = 300'000;  // an older reading is ignored (no request, no stop)
};

// Everything the controller reads. Setup only (vectors); the controller copies what it needs.
struct Config {
  model::LateralParams vehicle;   // physical car (sample_time_s = control.sample_time_s)
  double vehicle_length_m = 0.5;  // body length; the hedgehog sits at its centre
  LaneConfig lane;
  ControlConfig control;
  // Lane-change requests on a timetable: the configuration's schedule, then (simulator) the
  // scenario's requests.
  std::vector<ScheduledRequest> schedule;
  SafetyConfig safety;
  DepthConfig depth;
  // After a completed lane change, follow the V2V leader (leader_t) in the new lane with the
  // report's car-following controller scaled to this car (report part 3).
  follow::PlatoonConfig platoon;
  estimation::PoseFilterConfig estimator;
  actuation::ActuationConfig actuation;
  // Where learning samples come from: the estimator's states (as on the car), or — simulator
  // only, to check the learning path against K* — the true lateral state the caller supplies
  // in ControllerInput::reference_x.
  enum class LearningState { kEstimate, kSupplied } learning_state = LearningState::kEstimate;
};

// The speed a bin's nominal model is evaluated at (describe(), the default K̃0, the gain gate):
// the cruise or the follow speed when one lies in the bin (cruise first), else the bin's centre.
double bin_design_speed(const ControlConfig& control, int bin);

// Θ of eq. (25) (x_k = Θz_k) for y = (x1, x3), N = 2, on the nominal ZOH model of `vehicle` at
// `speed_mps`, and the closed loop z_{k+1} = F·z_k of u = −K̃z on that model (ρ(F) < 1: K̃
// stabilises it). Setup/offline: allocate, may throw std::invalid_argument.
Eigen::MatrixXd output_feedback_theta(const model::LateralParams& vehicle, double speed_mps);
Eigen::MatrixXd output_feedback_closed_loop(
    const Eigen::MatrixXd& theta,
    const Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize>& k);

// K̃0 of a speed bin for output feedback: control.output_feedback.k0 when given, else K0·Θ(v)
// at bin_design_speed(). Throws std::invalid_argument when Θ cannot be formed.
Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize> output_feedback_k0(
    const model::LateralParams& vehicle, const ControlConfig& control, int bin);

}  // namespace adpilot::control
