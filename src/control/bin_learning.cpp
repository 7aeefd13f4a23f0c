// One speed bin's learning and its acceptance gate (control/bin_learning.hpp).
#include "adpilot/control/bin_learning.hpp"

#include <cmath>
#include <cstddef>
#include <limits>

#include "adpilot/math/spectral_radius_fixed.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::control {

BinLearning::BinLearning(const Config& config, int bin, bool learned)
    : bin_(bin),
      output_mode_(config.control.feedback == ControlConfig::Feedback::kOutput),
      counts_only_(!output_mode_ && config.control.learn_from == ControlConfig::LearnFrom::kWindow),
      gain_size_(output_mode_ ? OutputFeedbackConfig::kGainSize : 4),
      learning_samples_(config.control.learning_samples),
      learns_(config.control.learn && !learned),
      trial_config_(config.control.trial),
      trial_ticks_(static_cast<int>(
          std::ceil(config.control.trial.duration_s / config.control.sample_time_s - 1e-9))),
      trial_wait_ticks_(static_cast<int>(
          std::ceil(config.control.trial.wait_s / config.control.sample_time_s - 1e-9))) {
  Eigen::Matrix<double, 1, 1> r;
  r(0, 0) = config.control.r;
  if (output_mode_) {
    Eigen::Matrix2d q_y = Eigen::Matrix2d::Zero();  // the cost on y = (x1, x3)
    q_y(0, 0) = config.control.q_diag(0);
    q_y(1, 1) = config.control.q_diag(2);
    output_learner_ =
        std::make_unique<OutputLearner>(q_y, r, config.control.output_feedback.learner);
    initial_k_ = output_feedback_k0(config.vehicle, config.control, bin);
    status_.k = ScheduleGain::Zero(1, gain_size_);
    status_.p = ValueMatrix::Zero(gain_size_, gain_size_);
  } else {
    // With control.learn_from: window the helper learns from the raw window; the loop only
    // counts the bin's transitions (no Givens sweep of Algorithm 2's data on the tick).
    if (!counts_only_) {
      const Eigen::Matrix4d q = config.control.q_diag.asDiagonal();
      learner_ = std::make_unique<Learner>(q, r, config.control.learner);
    }
    initial_k_ = config.control.k0;
  }
  const double v = bin_design_speed(config.control, bin);
  model::LateralParams car = config.vehicle;
  car.speed_mps = v;
  const model::LateralModel m = model::zoh_lateral_model(car);
  nominal_a_ = m.a;
  nominal_b_ = m.b;
  if (output_mode_) {
    nominal_z_loop_ = output_feedback_closed_loop(output_feedback_theta(config.vehicle, v),
                                                  Eigen::Matrix<double, 1, 6>::Zero());
  }
  status_.phase = learned ? LearnPhase::kApplied
                          : (config.control.learn ? LearnPhase::kExploring : LearnPhase::kIdle);
}

BinLearning::BinLearning(BinLearning&&) noexcept = default;
BinLearning& BinLearning::operator=(BinLearning&&) noexcept = default;
BinLearning::~BinLearning() = default;

void BinLearning::count(int samples, int rejected) noexcept {
  status_.samples = samples;
  status_.rejected_samples = rejected;
}

bool BinLearning::add_transition(const Eigen::Vector4d& x, double u_rad,
                                 const Eigen::Vector4d& x_next) noexcept {
  if (counts_only_) {
    // The learner's own rule for a transition it takes (StateFeedbackLearner::add_sample).
    if (x.allFinite() && std::isfinite(u_rad) && x_next.allFinite()) {
      ++counted_samples_;
    } else {
      ++counted_rejected_;
    }
    count(counted_samples_, counted_rejected_);
    return counted_samples_ >= learning_samples_;
  }
  if (!learner_) {
    return false;
  }
  Eigen::Matrix<double, 1, 1> u;
  u(0, 0) = u_rad;
  learner_->add_sample(x, u, x_next);
  count(learner_->sample_count(), learner_->rejected_count());
  return learner_->sample_count() >= learning_samples_;
}

bool BinLearning::add_output_row(double u_rad, const Eigen::Vector2d& y) noexcept {
  if (!output_learner_) {
    return false;
  }
  Eigen::Matrix<double, 1, 1> u;
  u(0, 0) = u_rad;
  output_learner_->add_sample(u, y);
  count(output_learner_->sample_count(), output_learner_->rejected_count());
  return output_learner_->sample_count() >= learning_samples_;
}

void BinLearning::start_episode() noexcept {
  if (output_learner_) {
    output_learner_->start_episode();
    count(output_learner_->sample_count(), output_learner_->rejected_count());
  }
}

double BinLearning::nominal_closed_loop_rho(const ScheduleGain& k) const noexcept {
  if (k.cols() != gain_size_) {
    return std::numeric_limits<double>::infinity();
  }
  if (output_mode_) {
    Eigen::Matrix<double, 6, 6> f = nominal_z_loop_;
    f.row(0) = -k;
    return math::spectral_radius_fixed(f);
  }
  const Eigen::Matrix4d f = nominal_a_ - nominal_b_ * k;
  return math::spectral_radius_fixed(f);
}

BinLearning::Outcome BinLearning::learn(const ScheduleGain& k_init, GainSchedule& gains) noexcept {
  if (output_mode_) {
    const OutputLearner::Gain k = k_init;
    return learn_with(*output_learner_, k, gains);
  }
  if (!learner_) {  // control.learn_from: window: the helper learns (finish_window)
    return conclude(false, k_init, "no in-loop learner with control.learn_from: window", gains);
  }
  const Learner::Gain k = k_init;
  return learn_with(*learner_, k, gains);
}

template <class L, class G>
BinLearning::Outcome BinLearning::learn_with(L& learner, const G& k_init,
                                             GainSchedule& gains) noexcept {
  BinStatus& st = status_;
  st.phase = LearnPhase::kLearning;
  const typename L::Result r = learner.learn(k_init);
  st.last_status = r.status;
  st.rank = r.rank;
  st.iterations = r.iterations;
  st.delta_p = r.iterations >= 2 ? r.delta_p[static_cast<std::size_t>(r.iterations - 2)] : 0.0;
  st.converged = r.converged;
  st.p = r.p;
  const char* message = r.message;
  if (r.ok() && !r.converged) {
    message = "policy iteration did not converge within the iteration limit";
  } else if (r.ok() && !r.k.allFinite()) {
    message = "non-finite gain";
  }
  const ScheduleGain k = r.k;
  return conclude(r.ok() && r.converged, k, message, gains);
}

BinLearning::Outcome BinLearning::conclude(bool ok, const ScheduleGain& k, const char* message,
                                           GainSchedule& gains) noexcept {
  BinStatus& st = status_;
  ++st.attempts;
  st.has_result = true;
  st.k = k;
  st.message = message;
  st.phase = LearnPhase::kValidating;
  const bool finite_k = k.allFinite();
  st.closed_loop_rho = nominal_closed_loop_rho(k);  // inf for a non-finite gain or wrong size
  const bool stabilising = st.closed_loop_rho <= kMaxClosedLoopRho;
  Outcome outcome;
  st.trial_breached = false;
  if (ok && finite_k && stabilising && trial_ticks_ > 0) {
    // Through the gate: the guarded trial decides (observe_trial).
    trial_k_ = k;
    trial_.start(
        trial_config_, trial_ticks_,
        reference_ticks_ > 0 ? reference_cost_ / static_cast<double>(reference_ticks_) : 0.0,
        trial_wait_ticks_);
    st.message = "on trial: drives lane keeping under watch";
    learns_ = false;
    outcome.trial = true;
    st.samples = sample_count();
    return outcome;
  }
  if (ok && finite_k && stabilising &&
      gains.set_learned(static_cast<std::size_t>(bin_), k.data(),
                        static_cast<std::size_t>(gain_size_))) {
    st.phase = LearnPhase::kApplied;
    st.message = "accepted";
    learns_ = false;
    outcome.accepted = true;
    outcome.finished = true;
    st.samples = sample_count();
    return outcome;
  }
  if (ok && !finite_k) {
    st.message = "non-finite gain";
  } else if (ok && !stabilising) {
    st.message =
        "refused: the gain does not stabilise the nominal model (closed-loop spectral radius "
        "above 0.995)";
  }
  refuse(&outcome);
  return outcome;
}

void BinLearning::refuse(Outcome* outcome) noexcept {
  reset_learner();  // the rejected count stays that of the attempt
  if (status_.attempts >= kMaxAttempts) {
    status_.phase = LearnPhase::kFailed;
    learns_ = false;  // stop exploring here; the fallback gain stays in use
    outcome->finished = true;
  } else {
    status_.phase = LearnPhase::kExploring;
    learns_ = true;
  }
}

void BinLearning::add_reference_cost(double stage_cost) noexcept {
  if (std::isfinite(stage_cost)) {
    reference_cost_ += stage_cost;
    ++reference_ticks_;
  }
}

bool BinLearning::observe_trial(double x1_m, double x3_rad, double stage_cost, GainSchedule& gains,
                                Outcome* outcome) noexcept {
  if (!trial_.active()) {
    return false;
  }
  const TrialVerdict v = trial_.observe(x1_m, x3_rad, stage_cost);
  if (v == TrialVerdict::kWaiting) {
    trial_message_.clear();
    trial_message_.text("on trial, not started: ").text(trial_.reason());
    status_.message = trial_message_.c_str();
    return false;
  }
  if (v == TrialVerdict::kRunning) {
    if (trial_.ticks_done() == 1 && trial_.ticks_waited() > 0) {
      trial_message_.clear();
      trial_message_.text("on trial: drives lane keeping under watch (started after ")
          .integer(trial_.ticks_waited())
          .text(" ticks waiting)");
      status_.message = trial_message_.c_str();
    }
    return false;
  }
  *outcome = Outcome{};
  trial_message_.clear();
  trial_message_.text(v == TrialVerdict::kPassed ? "trial passed: " : "trial breached (")
      .text(v == TrialVerdict::kPassed ? "" : to_string(v))
      .text(v == TrialVerdict::kPassed ? "" : "): ")
      .text(trial_.reason());
  status_.message = trial_message_.c_str();
  if (v == TrialVerdict::kPassed &&
      gains.set_learned(static_cast<std::size_t>(bin_), trial_k_.data(),
                        static_cast<std::size_t>(gain_size_))) {
    status_.phase = LearnPhase::kApplied;
    outcome->accepted = true;
    outcome->finished = true;
    return true;
  }
  status_.trial_breached = true;
  status_.last_status = adp::LearnStatus::kNotStabilising;
  refuse(outcome);
  return true;
}

void BinLearning::reset_learner() noexcept {
  if (learner_) {
    learner_->reset();
  } else if (output_learner_) {
    output_learner_->reset();
  }
  counted_samples_ = 0;
  counted_rejected_ = 0;
  status_.samples = sample_count();
}

int BinLearning::sample_count() const noexcept {
  if (counts_only_) {
    return counted_samples_;
  }
  return learner_ ? learner_->sample_count() : output_learner_->sample_count();
}

void BinLearning::await_window(std::int64_t now_us) noexcept {
  awaiting_ = true;
  awaiting_since_us_ = now_us;
  status_.phase = LearnPhase::kLearning;
}

bool BinLearning::finish_window(const WindowResult& result, GainSchedule& gains,
                                Outcome* outcome) noexcept {
  if (!awaiting_ || result.bin != bin_ || result.attempt != status_.attempts + 1) {
    return false;
  }
  awaiting_ = false;
  std::size_t n = 0;  // a copy of the reason (it is only valid during the tick)
  for (const char* c = result.reason; c != nullptr && *c != '\0' && n + 1 < message_.size(); ++c) {
    message_[n++] = *c;
  }
  message_[n] = '\0';
  status_.last_status = result.ok ? adp::LearnStatus::kOk : adp::LearnStatus::kNotStabilising;
  status_.iterations = result.iterations;
  status_.converged = result.ok;
  *outcome = conclude(result.ok, result.k, message_.data(), gains);
  return true;
}

bool BinLearning::expire_window(std::int64_t now_us, std::int64_t timeout_us, GainSchedule& gains,
                                Outcome* outcome) noexcept {
  if (!awaiting_ || now_us - awaiting_since_us_ <= timeout_us) {
    return false;
  }
  awaiting_ = false;
  status_.last_status = adp::LearnStatus::kNotStabilising;
  status_.iterations = 0;
  status_.converged = false;
  *outcome = conclude(false, ScheduleGain::Zero(1, gain_size_),
                      "refused: no result from the window's learning within "
                      "control.window_timeout_s",
                      gains);
  return true;
}

}  // namespace adpilot::control
