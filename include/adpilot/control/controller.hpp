// The daemon's functional core (docs/architecture.md, "Data path"): one call per
// tick takes what arrived (position fixes and IMU samples already fed to the estimator, the
// merged neighbour table, requests, operator and joystick state) and decides everything the
// outputs need — estimate → gap checker and manoeuvre (report §2.1.2, Fig. 7) → lateral control
// u = −K(speed)·x with exploration while learning → data storing and learning per speed bin
// (Algorithm 2, Fig. 3) → actuation (Table 1). No I/O, no clock, no allocation per tick: the
// shell (daemon.hpp) reads devices, writes the PCA9685, publishes telemetry and persists gains.
//
// Decisions the report leaves open, taken here:
// - Learning happens while the car holds a lane (keep or follow, engaged, no fault, not
//   manual), at a steady speed, in the bin of the target speed; a sample is the transition
//   between two consecutive such ticks about the same lane centre. "Steady" is judged from the
//   actuator's (slewed) speed target having held its value for kSpeedSettleS, not from the
//   speed estimate: eqs. (1)–(2) change with V_x, and a noisy estimate would either never look
//   steady or let acceleration data in.
//   Exploration η is added only while the car's bin is collecting.
// - u_k in a sample is the steering actually applied (after the actuator's clamp and slew and
//   the PCA9685's count quantisation, reported back by the shell through set_applied_steering),
//   not the controller's request: a 12-bit PWM count is 0.44° of steering, large against η.
// - What a bin learns from (control.learn_from): its raw window (WindowRecorder), handed to the
//   shell's helper thread, which identifies the car, runs Algorithm 2 on the smoothed states and
//   returns the gain in ControllerInput::window_result; or Algorithm 2 in the loop on the
//   estimator's states. Either way a gain is accepted only through BinLearning's gate
//   (converged, finite, ρ on the nominal model ≤ 0.995); otherwise the bin's data are cleared
//   and it collects again, at most kMaxLearningAttempts times; then it stops exploring in that
//   bin and keeps its fallback gain. The outcome is reported (adp_status_t.result) either way.
// - Faults (stale position, non-finite numbers, or any fault the shell raises: I2C, overruns,
//   serial) disengage: outputs neutral (driving type 0) at once, the manoeuvre returns to keep
//   lane in the lane nearest the car. Re-engaging needs an ENGAGE (operator command or joystick)
//   after every fault has cleared, or — with safety.engage_on_start — happens by itself once
//   the faults have been clear for kAutoReengageUs.
// - Implausible position (FAULT_IMPLAUSIBLE_POSITION, safety.plausibility): a fix outside the map
//   or unreachable from the previous one never reaches the filter (safety/fix_plausibility.hpp)
//   and holds the fault until fixes have been plausible for hold_us; the estimate more than
//   off_road_m outside the road's outer lane edges is the same fault, so the controller never
//   steers from a lateral error beyond the road. A filter re-initialisation (it accepted a jump
//   after a run of gated fixes) disengages and needs an explicit ENGAGE, even with
//   engage_on_start.
// - Depth rules (config `depth:`, the report's Figs. 16-17), on fresh readings only: holding a
//   lane, centre < obstacle_centre_m and left > clear_left_m request a change to the left (once);
//   once the car is in the new lane (its nearest lane is the target), centre <
//   emergency_centre_m is an emergency stop: neutral, disengaged, latched until an ENGAGE.
// - Manual driving (joystick deadman held) overrides autonomy: driving type 1 limits, steering
//   ±30° from the stick (+ = right on the stick, + = left for the car), speed ±0.3 m/s.
// - Output feedback (control.feedback: output, report §2.3): u = −K̃(speed)·z with
//   z_k = [u_{k−1}, u_{k−2}, y_{k−1}, y_{k−2}], y = (x1, x3) — lateral offset from the target
//   lane's centre and heading error; the velocities x2, x4 are not used. The input history holds
//   the steering actually applied (as for learning); the output history is kept about the map
//   origin and re-expressed about the target lane's centre every tick, so a change of target
//   lane shifts y1 of the whole history at once (x_k = Θz_k stays true about the new centre).
//   Until N = 2 valid ticks are in the history (after start or a position loss) the feedback
//   is zero. Learning (Algorithm 4) streams rows (u_k, y_k) of consecutive collecting ticks; a
//   gap starts a new episode. An unlearned bin starts from K̃0 = K0·Θ(v) of its design speed
//   unless control.output_feedback.k0 is given.
// - Platoon mode (config `platoon:`, report part 3 after the lane change): once the change is
//   complete (follow lane) and the V2V leader platoon.leader_id is in the target lane, the car
//   follows it with follow::PlatoonFollower (the report's follower controller scaled to this
//   car): its speed command and steering replace the cruise speed and −K·x. The car's side slip
//   is not estimated and is taken as 0. A platoon fault (stale, behind, too close, non-finite)
//   keeps the lane with −K·x (or −K̃·z) and brakes at max_decel_mps2; the leader leaving the lane
//   or the manoeuvre leaving follow lane ends platooning. No learning while platooning.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/adp/exploration.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/control/bin_learning.hpp"
#include "adpilot/control/config.hpp"
#include "adpilot/control/depth_rules.hpp"
#include "adpilot/control/engagement.hpp"
#include "adpilot/control/gain_schedule.hpp"
#include "adpilot/control/window_recorder.hpp"
#include "adpilot/estimation/lateral_observer.hpp"
#include "adpilot/estimation/pose_filter.hpp"
#include "adpilot/follow/platoon.hpp"
#include "adpilot/safety/fix_plausibility.hpp"
#include "adpilot/safety/manoeuvre.hpp"

namespace adpilot::control {

using OutputHistory = OutputFeedbackConfig::Learner::Z;

// Bits of health_t.active_faults.
namespace fault {
// 8 and 128 (invalid gain, telemetry down) were never raised and are retired: an unusable gain
// is refused where it is learned or loaded, and losing telemetry does not make driving unsafe
// (the operator's heartbeat, safety.command_timeout_us, covers the link). Never reuse a bit.
constexpr std::uint32_t kPositionStale = 1, kI2c = 2, kNonFinite = 4, kOverrunStreak = 16,
                        kSerial = 32, kCommandTimeout = 64, kImplausiblePosition = 256;
}  // namespace fault

// A joystick's state as the controller needs it (the shell maps hal::JoystickState onto it).
struct JoystickInput {
  bool connected = false;
  bool manual_active = false;  // manual commands are live (deadman held, no e-stop held)
  double steering = 0.0;       // [−1, 1], + = right; 0 unless manual_active
  double throttle = 0.0;       // [−1, 1], + = forward; 0 unless manual_active
  bool estop_held = false;
  // Press-edge counters: a change from the previous tick is a press.
  std::uint32_t engage_presses = 0, estop_presses = 0;
  std::uint32_t change_left_presses = 0, change_right_presses = 0;
};

// What the operator (LCM command, joystick) asked for this tick.
struct OperatorInput {
  bool engage = false;     // ENGAGE (edge)
  bool disengage = false;  // DISENGAGE or STOP (edge): neutral until the next ENGAGE
  safety::Request request = safety::Request::kNone;
  const JoystickInput* joystick = nullptr;  // null: no joystick
};

struct ControllerInput {
  std::int64_t now_us = 0;        // monotonic µs, the estimator's sample clock
  std::int64_t now_epoch_us = 0;  // UNIX-epoch µs, the neighbour utimes' clock
  double dt_s = 0.083;            // tick length for the actuator's slew
  const safety::NeighbourTable* neighbours = nullptr;
  OperatorInput op;
  std::uint32_t shell_faults = 0;  // fault:: bits the shell detected (I2C, overruns, serial)
  // Epoch µs of the newest accepted operator command (any code; 0 = none yet), for
  // safety.command_timeout_us: a ground station's heartbeat.
  std::int64_t last_command_epoch_us = 0;
  // The newest depth-camera reading (depth_t), for the depth rules of `depth:` (Figs. 16-17).
  DepthReading depth;
  // Config::LearningState::kSupplied only (the simulator's sim.learning_state: truth): an
  // external measurement of the lateral state about the map's Y = 0 line (the shell's
  // runtime::StateReference), used for learning instead of the estimate.
  bool reference_valid = false;
  Eigen::Vector4d reference_x = Eigen::Vector4d::Zero();
  // control.learn_from: window: the helper's result for a bin's window, when one arrived since
  // the last tick (null otherwise). Only valid during the tick.
  const WindowResult* window_result = nullptr;
  // The newest leader_t of platoon.leader_id (V2V), for the platoon mode.
  bool leader_valid = false;
  std::int64_t leader_utime_us = 0;  // epoch µs
  int leader_lane = -1;
  follow::LeaderState leader;
};

struct ControllerOutput {
  std::int64_t now_us = 0;
  estimation::PoseEstimate pose;
  bool lateral_valid = false;
  Eigen::Vector4d x = Eigen::Vector4d::Zero();  // lateral error state about the target lane
  // x2 and x4 of x come from the identified model's observer (learning issue, item 5) this
  // tick; x_kinematic is the pose filter's reading (lateral_state(): x2 = v·sin ψ), which x is
  // otherwise.
  bool observer_active = false;
  Eigen::Vector4d x_kinematic = Eigen::Vector4d::Zero();
  double lane_centre_y_m = 0.0;                      // of the target lane
  int current_lane = -1;                             // lane nearest the car, -1 unknown
  safety::Request request = safety::Request::kNone;  // this tick's request (any source)
  safety::ManoeuvreOutput manoeuvre;
  bool engaged = false;
  std::uint32_t engage_refused_faults = 0;  // this tick's ENGAGE was refused by these faults
  bool manual = false;
  bool depth_request = false;   // the depth rule asked for the change to the left this tick
  bool emergency_stop = false;  // latched: an obstacle ahead in the new lane (depth rule)
  // Platoon mode: following the leader this tick, and the follower's output (when platooning)
  // or why not (platoon_reason).
  bool platooning = false;
  follow::PlatoonOutput platoon;
  const char* platoon_reason = "platoon mode off";
  std::uint32_t active_faults = 0;  // fault:: bits, including the shell's
  std::uint32_t new_faults = 0;     // bits that became active this tick
  // Control.
  int speed_bin = 0;
  double speed_bin_mps = 0.0;
  ScheduleGain k = ScheduleGain::Zero(1, 4);  // gain in use (K on x, or K̃ on z)
  bool k_learned = false;                     // the bin's own learned gain
  // Output feedback: z about the target lane's centre, and whether its history was full.
  bool output_feedback = false;
  bool history_ready = false;
  OutputHistory z = OutputHistory::Zero();
  double u_feedback_rad = 0.0;  // −K·x or −K̃·z
  double exploration_rad = 0.0;
  double u_request_rad = 0.0;  // clamped sum (before actuation)
  actuation::DriveCommand command;
  actuation::ActuatorOutput actuator;
  // Learning.
  bool learning_event = false;  // learn() ran, or a guarded trial ended, this tick
  bool gain_accepted = false;   // ... and its gain was installed (the trial passed)
  bool trial_started = false;   // ... and its gain passed the gate: the guarded trial starts
  bool trial_ended = false;     // ... the guarded trial ended (accepted: passed, else breached)
  int learned_bin = -1;         // the bin learn() ran for
  bool on_trial = false;        // the trial gain of the speed bin drives this tick (out.k)
  double stage_cost = 0.0;      // xᵀQx + uᵀRu of this tick (x now, u the last applied)
  // The raw learning window of this bin's attempt is complete (Controller::window(), until the
  // next tick; learned_bin names the bin): the shell hands it to a helper thread that writes it
  // (ident/raw_window.hpp) and, with control.learn_from: window, learns from it.
  bool window_ready = false;
};

class Controller {
 public:
  static constexpr int kMaxBins = 16;
  // A learned gain must stabilise the nominal model of its bin with this margin: positive
  // definiteness of P or convergence of the iteration is not a stability test (an accepted gain
  // could otherwise destabilise the car).
  static constexpr double kMaxClosedLoopRho = BinLearning::kMaxClosedLoopRho;
  static constexpr int kMaxLearningAttempts = BinLearning::kMaxAttempts;
  static constexpr std::int64_t kAutoReengageUs = Engagement::kAutoReengageUs;
  static constexpr double kSpeedSettleS = 2.0;
  // The observer of x2 and x4 runs while the commanded speed is within this fraction of the
  // speed its model was identified at.
  static constexpr double kObserverSpeedBand = 0.25;

  using Learner = BinLearning::Learner;
  using OutputLearner = BinLearning::OutputLearner;

  // Setup (may throw std::invalid_argument): `config` must be valid (runtime's
  // load_daemon_config() checks every field). `gains` holds K0 and the gains learned before
  // (loaded by the caller from the gain file); the controller owns it from here and installs
  // the gains it learns.
  Controller(const Config& config, GainSchedule gains);

  // Estimator inputs between ticks. RT-safe.
  estimation::SampleResult add_fix(const estimation::PositionFix& fix) noexcept;
  estimation::SampleResult add_imu(const estimation::ImuSample& imu) noexcept;

  // One tick. RT-safe: no allocation, no exceptions, no I/O.
  const ControllerOutput& tick(const ControllerInput& input) noexcept;

  // The steering angle actually applied this tick (rad, + = left), after the actuator and the
  // PWM quantisation; the next tick's learning sample uses it. RT-safe.
  void set_applied_steering(double steering_rad) noexcept;

  // The identified model (A_id, B_id: ZOH at t_s and speed_mps) of a bin whose gain came from its
  // window: the observer of x2 and x4 uses it (set from the helper's result during a run; the
  // shell restores it at start for a loaded gain from the window that gave that gain). RT-safe.
  void install_model(int bin, const Eigen::Matrix4d& a, const Eigen::Vector4d& b,
                     double speed_mps) noexcept;
  // The same with the steering servo in the model: its ZOH (F, G) on z = (x, δ).
  void install_servo_model(int bin, const Eigen::Matrix<double, 5, 5>& f,
                           const Eigen::Matrix<double, 5, 1>& g, double speed_mps) noexcept;
  bool has_model(int bin) const noexcept {
    return bin >= 0 && bin < bin_count_ && models_[static_cast<std::size_t>(bin)].valid;
  }

  // Outputs to neutral now (shell fault outside a tick, shutdown). RT-safe.
  const actuation::ActuatorOutput& hold_neutral(double dt_s) noexcept;

  const ControllerOutput& output() const noexcept { return out_; }
  const BinStatus& bin_status(int bin) const noexcept {
    return bins_[static_cast<std::size_t>(bin)].status();
  }
  // ρ of the closed loop of gain k (4 entries, or 6 with output feedback) on the bin's nominal
  // model at the bin's design speed: eqs. (1)-(2) from the configured vehicle (zero-order hold at
  // the sample time); for K̃ the z loop of eq. (25). Allocation-free.
  double nominal_closed_loop_rho(int bin, const ScheduleGain& k) const noexcept;
  int bin_count() const noexcept { return bin_count_; }
  int gain_size() const noexcept { return gain_size_; }
  // The gain a bin drives with: its learned gain, else (fallback_to_nearest_learned) the
  // nearest learned bin's, else its initial K0 / K̃0. `learned`: it is the bin's own. RT-safe.
  ScheduleGain gain_for_bin(int bin, bool* learned) const noexcept;
  bool output_feedback() const noexcept { return output_mode_; }
  // Rank the learner needs: (17) 15 for state feedback, (30) 28 for output feedback.
  int rank_required() const noexcept {
    return output_mode_ ? OutputLearner::kUnknowns : Learner::kUnknowns;
  }
  const estimation::PoseFilter& filter() const noexcept { return filter_; }
  const safety::FixPlausibility& plausibility() const noexcept { return plausibility_; }
  const safety::Manoeuvre& manoeuvre() const noexcept { return manoeuvre_; }
  const actuation::Actuator& actuator() const noexcept { return actuator_; }
  const GainSchedule& gains() const noexcept { return gains_; }
  // The raw learning window being recorded, or the one just completed (window_ready).
  const WindowRecorder& window() const noexcept { return window_; }
  // True once learning has first finished in some bin (gain accepted or given up), or from the
  // first tick when the start bin does not learn; settled_us() is when (schedule entries with
  // after_learning count from it).
  bool learning_settled() const noexcept { return settled_; }
  std::int64_t settled_us() const noexcept { return settled_us_; }
  std::uint64_t ticks() const noexcept { return ticks_; }

 private:
  using Gain = ScheduleGain;
  struct Pending {  // the previous tick's learning candidate (x_k, u_k); y_k = (x_k(0), x_k(2))
    bool valid = false;
    int bin = -1;
    int lane = -1;
    Eigen::Vector4d x = Eigen::Vector4d::Zero();
    double u_rad = 0.0;
  };

  // What one tick's stages hand on to the next (tick() in controller.cpp).
  struct TickState {
    safety::ManoeuvreOutput previous_manoeuvre;  // the manoeuvre before this tick's step
    std::uint32_t faults = 0;
    bool pose_ok = false;
    estimation::LateralEstimate lateral;   // about the target lane's centre, after the decision
    double v_target = 0.0;                 // the lane's speed, m/s
    bool collecting = false;               // this tick's sample goes to the bin's learner
    bool autonomous_lane_keeping = false;  // engaged, autonomous, no fault, holding the lane
    double u_rad = 0.0;                    // feedback + exploration, clamped
  };
  // The stages of tick(), in order.
  void begin_tick(const ControllerInput& in) noexcept;
  void estimate(const ControllerInput& in, TickState& t) noexcept;
  void decide(const ControllerInput& in, TickState& t) noexcept;
  safety::Request depth_rules(const ControllerInput& in, safety::Request request) noexcept;
  void platoon_step(const ControllerInput& in, const TickState& t) noexcept;
  // x2 and x4 from the observer on the speed bin's identified model, when it has one.
  void observe(const ControllerInput& in, TickState& t) noexcept;
  void control_law(const ControllerInput& in, TickState& t) noexcept;
  // The guarded trial of the speed bin's gain on this tick (before its gain is chosen).
  void trial_step(const ControllerInput& in, TickState& t) noexcept;
  double stage_cost(const Eigen::Vector4d& x) const noexcept;
  void store_sample(const ControllerInput& in, const TickState& t) noexcept;
  void record_window(const ControllerInput& in, const TickState& t) noexcept;
  const ControllerOutput& actuate(const ControllerInput& in, const TickState& t) noexcept;

  int lane_of(double y_m) const noexcept;
  bool off_road(double y_m) const noexcept;  // beyond the road's outer edges by off_road_m
  double lane_centre_y(int lane) const noexcept;
  void learn_bin(int bin, std::int64_t now_us) noexcept;
  // control.learn_from: window: a result from the helper, and the timeout of those awaited.
  void window_learning(const ControllerInput& in) noexcept;
  void report_learning(int bin, const BinLearning::Outcome& outcome, std::int64_t now_us) noexcept;
  // Stores this tick's applied steering and output for output feedback (every tick's end).
  void record_history(bool y_valid, double x1_about_origin_m, double x3_rad) noexcept;
  OutputHistory history_about(double lane_centre_y_m) const noexcept;
  double lateral_sign() const noexcept;
  // The steering the actuator's output stands for (rad), before the shell reports the chip's.
  double actuator_steering_rad() const noexcept;
  // The actuator has commanded v_target for kSpeedSettleS.
  bool speed_steady(std::int64_t now_us, double v_target) const noexcept;
  void settle(std::int64_t now_us) noexcept;
  safety::Request scheduled_request(std::int64_t now_us) noexcept;

  Config config_;
  GainSchedule gains_;
  estimation::PoseFilter filter_;
  safety::FixPlausibility plausibility_;
  std::uint64_t filter_resets_seen_ = 0;  // PoseFilterStats::resets at the last tick
  safety::Manoeuvre manoeuvre_;
  actuation::Actuator actuator_;
  adp::SumOfSinusoids exploration_;
  int bin_count_ = 0;
  bool output_mode_ = false;
  int gain_size_ = 4;
  std::vector<BinLearning> bins_;  // one per speed bin, at setup
  struct IoHistory {               // newest first: the applied steering and y about the map origin
    int count = 0;
    std::array<double, OutputFeedbackConfig::kObservations> u_rad{};
    std::array<double, OutputFeedbackConfig::kObservations> x1_m{};
    std::array<double, OutputFeedbackConfig::kObservations> x3_rad{};
  };
  IoHistory history_;
  std::unique_ptr<follow::PlatoonFollower> platoon_;  // platoon.enabled: allocated at setup
  bool history_pushed_ = false;   // this tick's entry is history_[0] (set_applied_steering)
  bool window_u_pushed_ = false;  // this tick's u is the window's newest (set_applied_steering)
  // The identified model of each speed bin whose gain came from its window (installed when the
  // gain passed the gate, dropped when its trial breached), and the observer that uses it.
  struct BinModel {
    bool valid = false;
    bool servo = false;  // f, g (on z = (x, δ)) instead of a, b
    Eigen::Matrix4d a = Eigen::Matrix4d::Identity();
    Eigen::Vector4d b = Eigen::Vector4d::Zero();
    Eigen::Matrix<double, 5, 5> f = Eigen::Matrix<double, 5, 5>::Identity();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    double speed_mps = 0.0;
  };
  std::array<BinModel, kMaxBins> models_{};
  // The slot of `bin` marked valid at speed_mps (the observer reset if it ran on it), or null
  // when the bin, the model (`finite`) or the speed is not usable.
  BinModel* model_slot(int bin, bool finite, double speed_mps) noexcept;
  estimation::LateralObserver observer_;
  int observer_bin_ = -1;
  double applied_rad_ = 0.0;       // the steering applied over the last tick (observer's input)
  bool applied_reported_ = false;  // set_applied_steering gave applied_rad_ since the last tick
  Pending pending_;
  double settled_speed_mps_ = 0.0;  // the actuator's speed target being timed
  std::int64_t speed_settled_since_us_ = -1;
  WindowRecorder window_;  // the raw learning window of the collecting bin
  Engagement engagement_;  // the operator rules
  DepthRules depth_;       // the depth camera's rules
  std::uint32_t previous_faults_ = 0;
  bool settled_ = false;
  std::int64_t settled_us_ = -1;
  std::int64_t start_us_ = -1;
  std::int64_t start_epoch_us_ = -1;
  struct Scheduled {
    ScheduledRequest entry;
    bool fired = false;
  };
  std::vector<Scheduled> schedule_;  // config.schedule, sized at setup
  std::uint64_t ticks_ = 0;
  ControllerOutput out_;
};

}  // namespace adpilot::control
