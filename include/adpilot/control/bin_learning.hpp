// One speed bin's learning (Algorithm 2 for state feedback, Algorithm 4 for output feedback):
// the bin's learner and its samples, the exploration step counter, the status reported in
// adp_status_t, and the acceptance gate.
//
// A learned gain is accepted only if the learner returns kOk, converged, with a finite K (the
// learner already requires the final P ≻ 0) that stabilises the bin's nominal model with margin:
// ρ(A − BK) ≤ kMaxClosedLoopRho for K, or ρ of the z loop of eq. (25) for K̃, the model being
// eqs. (1)-(2) of the configured vehicle at the bin's design speed (zero-order hold at the
// sample time). Positive definiteness of P or convergence of the iteration is not a stability
// test. A gain through that gate then drives a guarded trial (gain_trial.hpp, unless
// control.trial.duration_s is 0) and is installed only when the trial passes. Otherwise — gate
// or trial — the bin's data are cleared and it collects again, at most kMaxAttempts times; then
// it stops exploring and keeps its fallback gain.
// Setup allocates (the learner); everything after it is RT-safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>

#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/control/config.hpp"
#include "adpilot/control/gain_schedule.hpp"

namespace adpilot::control {

// A gain of the schedule: K (1×4, state feedback) or K̃ (1×6, output feedback), and its value
// matrix P or P̃. Fixed maximum sizes: no heap allocation.
constexpr int kMaxGainSize = OutputFeedbackConfig::kGainSize;
using ScheduleGain = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxGainSize>;
using ValueMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxGainSize, kMaxGainSize>;

enum class LearnPhase : std::uint8_t {  // adp_status_t.PHASE_*
  kIdle = 0,
  kExploring = 1,
  kLearning = 2,
  kValidating = 3,
  kApplied = 4,
  kFailed = 5,
};

// The learner's state for one speed bin (adp_status_t).
struct BinStatus {
  LearnPhase phase = LearnPhase::kIdle;
  int samples = 0;
  int rejected_samples = 0;
  int attempts = 0;
  adp::LearnStatus last_status = adp::LearnStatus::kOk;
  bool has_result = false;  // a learn() ran
  const char* message = "";
  adp::RankReport rank;
  int iterations = 0;
  double delta_p = 0.0;
  bool converged = false;
  ScheduleGain k = ScheduleGain::Zero(1, 4);  // the last result (4 or 6 entries)
  ValueMatrix p = ValueMatrix::Zero(4, 4);
  // ρ of the last result's closed loop on the nominal model (A − BK, or the z loop of K̃); a gain
  // is accepted only when it is <= BinLearning::kMaxClosedLoopRho.
  double closed_loop_rho = 0.0;
  bool trial_breached = false;  // the last attempt's gain failed its guarded trial
};

// The result of learning from a bin's raw window (control.learn_from: window), computed off the
// loop (ident::learn_from_window) and handed back to the controller through ControllerInput.
struct WindowResult {
  int bin = -1;
  int attempt = 0;  // the attempt it answers (BinStatus::attempts + 1 when handed over)
  bool ok = false;  // identification, Algorithm 2 and its cross-check all accepted
  ScheduleGain k = ScheduleGain::Zero(1, 4);  // K (or K̃ = K·Θ of the identified model)
  double identified_rho = 0.0;                // ρ(A_id − B_id K)
  int iterations = 0;                         // Algorithm 2's policy evaluations
  const char* reason = "";                    // "accepted" or why not; valid during the tick
  // The identified model (A_id, B_id: ZOH at t_s and model_speed_mps, the window's mean speed)
  // for the state observer of x2 and x4 (estimation/lateral_observer.hpp); valid when ok.
  bool model_valid = false;
  Eigen::Matrix4d a_id = Eigen::Matrix4d::Identity();
  Eigen::Vector4d b_id = Eigen::Vector4d::Zero();
  double model_speed_mps = 0.0;
  // With the steering servo in the model (model::ServoLateralModel): its 5-state ZOH (F, G) on
  // z = (x, δ), which the observer then uses instead of (A_id, B_id).
  bool model_servo = false;
  Eigen::Matrix<double, 5, 5> f_id = Eigen::Matrix<double, 5, 5>::Identity();
  Eigen::Matrix<double, 5, 1> g_id = Eigen::Matrix<double, 5, 1>::Zero();
};

class BinLearning {
 public:
  static constexpr double kMaxClosedLoopRho = 0.995;
  static constexpr int kMaxAttempts = 3;

  using Learner = adp::StateFeedbackLearner<4, 1>;
  using OutputLearner = OutputFeedbackConfig::Learner;

  // Bin `bin` of `config`'s schedule; `learned` says whether the gain file already has its gain
  // (then it never collects). Throws std::invalid_argument when K̃0 or Θ cannot be formed.
  BinLearning(const Config& config, int bin, bool learned);
  BinLearning(BinLearning&&) noexcept;
  BinLearning& operator=(BinLearning&&) noexcept;
  ~BinLearning();

  // The bin still collects, explores and learns.
  bool collecting() const noexcept { return learns_ && !awaiting_; }
  // The next step of the exploration signal's sample counter for this bin.
  long next_exploration_step() noexcept { return explore_k_++; }
  const ScheduleGain& initial_gain() const noexcept { return initial_k_; }
  const BinStatus& status() const noexcept { return status_; }

  // Data storing (step 1). State feedback: the transition (x_k, u_k, x_{k+1}). Output
  // feedback: row k of the record (u_k applied, y_k measured), or a gap (start_episode: rows
  // must be consecutive ticks about one lane centre). Returns true when the bin has enough
  // samples to learn (learning_samples).
  bool add_transition(const Eigen::Vector4d& x, double u_rad,
                      const Eigen::Vector4d& x_next) noexcept;
  bool add_output_row(double u_rad, const Eigen::Vector2d& y) noexcept;
  void start_episode() noexcept;

  struct Outcome {
    bool accepted = false;  // the gain is installed in `gains`
    bool finished = false;  // accepted, or the last attempt was refused (the bin stops learning)
    bool trial = false;     // the gain passed the gate and starts its guarded trial
  };
  // Steps 2-4 from `k_init` and the acceptance gate above; an accepted gain is installed in
  // `gains`. RT-safe (the learner's fixed-size least squares).
  Outcome learn(const ScheduleGain& k_init, GainSchedule& gains) noexcept;

  // control.learn_from: window. The bin has its samples and its window went to the helper:
  // it stops collecting until finish_window() or the timeout (expire_window()).
  void await_window(std::int64_t now_us) noexcept;
  bool awaiting_window() const noexcept { return awaiting_; }
  // The helper's result for this bin: the acceptance gate above (besides the helper's own
  // checks: ρ(A_id − B_id K) ≤ 0.995 on the identified model, Algorithm 1 agreeing); an
  // accepted gain is installed in `gains`. Ignored (false) when the bin awaits no result or it
  // answers another attempt.
  bool finish_window(const WindowResult& result, GainSchedule& gains, Outcome* outcome) noexcept;
  // No result for longer than the timeout: a refused attempt. Returns true when it expired.
  bool expire_window(std::int64_t now_us, std::int64_t timeout_us, GainSchedule& gains,
                     Outcome* outcome) noexcept;

  // The guarded trial (gain_trial.hpp). While on trial the bin neither collects nor installs;
  // the controller drives lane keeping with trial_gain() and reports each tick to
  // observe_trial(), which installs the gain in `gains` when the trial passes and refuses the
  // attempt on a breach (the gain is dropped: the fallback drives from that tick on).
  bool on_trial() const noexcept { return trial_.active(); }
  // On trial but not started (gain_trial.hpp): the previous gain drives.
  bool trial_waiting() const noexcept { return trial_.waiting(); }
  const ScheduleGain& trial_gain() const noexcept { return trial_k_; }
  const GainTrial& trial() const noexcept { return trial_; }
  // The measured stage cost of one collecting tick under the bin's current gain: the trial's
  // reference.
  void add_reference_cost(double stage_cost) noexcept;
  // One tick the trial gain drove. Returns true when the trial ended (passed or breached) and
  // fills `outcome`.
  bool observe_trial(double x1_m, double x3_rad, double stage_cost, GainSchedule& gains,
                     Outcome* outcome) noexcept;

  // ρ of the closed loop of gain k (4 entries, or 6 with output feedback) on the nominal model;
  // +inf for a gain of the wrong size or a non-finite one. Allocation-free.
  double nominal_closed_loop_rho(const ScheduleGain& k) const noexcept;

 private:
  template <class L, class G>
  Outcome learn_with(L& learner, const G& k_init, GainSchedule& gains) noexcept;
  // Accept `k` (after the gate) or refuse with `message`, then collect again or give up.
  Outcome conclude(bool ok, const ScheduleGain& k, const char* message,
                   GainSchedule& gains) noexcept;
  void reset_learner() noexcept;
  // After a refused attempt (gate or trial): collect again, or give up after kMaxAttempts.
  void refuse(Outcome* outcome) noexcept;
  int sample_count() const noexcept;  // of the mode's learner
  void count(int samples, int rejected) noexcept;

  int bin_ = 0;
  bool output_mode_ = false;
  bool counts_only_ = false;  // state feedback from the window: transitions counted, not stored
  int counted_samples_ = 0, counted_rejected_ = 0;
  int gain_size_ = 4;
  int learning_samples_ = 100;
  bool learns_ = false;
  bool awaiting_ = false;
  std::int64_t awaiting_since_us_ = 0;
  std::array<char, 192> message_{};  // the window result's reason (BinStatus::message)
  long explore_k_ = 0;
  std::unique_ptr<Learner> learner_;               // state feedback
  std::unique_ptr<OutputLearner> output_learner_;  // output feedback
  Eigen::Matrix4d nominal_a_ = Eigen::Matrix4d::Zero();
  Eigen::Vector4d nominal_b_ = Eigen::Vector4d::Zero();
  Eigen::Matrix<double, 6, 6> nominal_z_loop_ = Eigen::Matrix<double, 6, 6>::Zero();
  TrialConfig trial_config_;
  int trial_ticks_ = 0;       // control.trial.duration_s in ticks; 0 = no trial
  int trial_wait_ticks_ = 0;  // control.trial.wait_s in ticks
  GainTrial trial_;
  ScheduleGain trial_k_ = ScheduleGain::Zero(1, 4);
  double reference_cost_ = 0.0;  // Σ stage cost of the collecting ticks
  long reference_ticks_ = 0;
  TextBuffer<192> trial_message_;                      // BinStatus::message after a trial
  ScheduleGain initial_k_ = ScheduleGain::Zero(1, 4);  // K0, or K̃0 of the bin
  BinStatus status_;
};

}  // namespace adpilot::control
