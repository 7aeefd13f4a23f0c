// The controller's learning half: data storing per speed bin (Algorithm 2 / 4, steps 1-4), the
// raw window for the shell's identification helper, the output history z of eq. (25), the gain
// each bin starts from, and the outcome of each attempt. The tick itself is controller.cpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include "adpilot/control/controller.hpp"
#include "adpilot/math/constants.hpp"

namespace adpilot::control {

double Controller::nominal_closed_loop_rho(int bin, const ScheduleGain& k) const noexcept {
  if (bin < 0 || bin >= bin_count_) {
    return std::numeric_limits<double>::infinity();
  }
  return bins_[static_cast<std::size_t>(bin)].nominal_closed_loop_rho(k);
}

void Controller::record_history(bool y_valid, double x1_about_origin_m, double x3_rad) noexcept {
  history_pushed_ = false;
  if (!output_mode_) {
    return;
  }
  if (!y_valid || !std::isfinite(x1_about_origin_m) || !std::isfinite(x3_rad)) {
    history_.count = 0;  // z would span the gap: refill from fresh measurements
    return;
  }
  const double applied = actuator_steering_rad();
  for (std::size_t i = history_.u_rad.size() - 1; i > 0; --i) {
    history_.u_rad[i] = history_.u_rad[i - 1];
    history_.x1_m[i] = history_.x1_m[i - 1];
    history_.x3_rad[i] = history_.x3_rad[i - 1];
  }
  history_.u_rad[0] = applied;
  history_.x1_m[0] = x1_about_origin_m;
  history_.x3_rad[0] = x3_rad;
  history_.count = std::min(history_.count + 1, OutputFeedbackConfig::kObservations);
  history_pushed_ = true;
}

OutputHistory Controller::history_about(double lane_centre_y_m) const noexcept {
  // x1 about a centre c is x1 about the origin minus sign·c (estimation::lateral_state).
  const double shift = lateral_sign() * lane_centre_y_m;
  constexpr int n = OutputFeedbackConfig::kObservations;
  OutputHistory z;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    z(i) = history_.u_rad[k];
    z(n + 2 * i) = history_.x1_m[k] - shift;
    z(n + 2 * i + 1) = history_.x3_rad[k];
  }
  return z;
}

ScheduleGain Controller::gain_for_bin(int bin, bool* learned) const noexcept {
  Gain k;
  const auto b = static_cast<std::size_t>(bin);
  int source = -1;
  if (gains_.is_learned(b)) {
    source = bin;
  } else if (config_.control.fallback_to_nearest_learned) {
    for (int d = 1; d < bin_count_ && source < 0; ++d) {
      const int below = bin - d, above = bin + d;
      if (below >= 0 && gains_.is_learned(static_cast<std::size_t>(below))) {
        source = below;
      } else if (above < bin_count_ && gains_.is_learned(static_cast<std::size_t>(above))) {
        source = above;
      }
    }
  }
  if (source < 0) {
    *learned = false;
    return bins_[b].initial_gain();
  }
  const std::vector<double>& g = gains_.gain_for_bin(static_cast<std::size_t>(source));
  k.resize(1, gain_size_);
  for (int i = 0; i < gain_size_; ++i) {
    k(0, i) = g[static_cast<std::size_t>(i)];
  }
  *learned = source == bin;
  return k;
}

void Controller::learn_bin(int bin, std::int64_t now_us) noexcept {
  BinLearning& unit = bins_[static_cast<std::size_t>(bin)];
  // This attempt's window is complete; the next attempt (after a refusal) records a new one.
  out_.window_ready = window_.active() && window_.bin() == bin;
  window_.stop();
  out_.learned_bin = bin;
  if (config_.control.learn_from == ControlConfig::LearnFrom::kWindow) {
    // The shell's helper learns from the window (the bin collects on this tick, so its window
    // is open: record_window ran first); the result comes back in ControllerInput.
    unit.await_window(now_us);
    return;
  }
  bool learned_source = false;
  const Gain k_init = gain_for_bin(bin, &learned_source);
  report_learning(bin, unit.learn(k_init, gains_), now_us);
}

void Controller::report_learning(int bin, const BinLearning::Outcome& outcome,
                                 std::int64_t now_us) noexcept {
  out_.learning_event = true;
  out_.learned_bin = bin;
  out_.gain_accepted = outcome.accepted;
  out_.trial_started = outcome.trial;
  // A schedule's after_learning requests count from the bin's final verdict: accepted after its
  // trial, or failed. (Not from the trial's start: the trial would be paused by the lane change
  // — its ticks count only in lane keeping — and, waiting for the car to come back inside half
  // its envelope, it can outlast the request's delay.)
  if (outcome.finished) {
    settle(now_us);
  }
}

double Controller::stage_cost(const Eigen::Vector4d& x) const noexcept {
  // The last applied steering (the chip's, from set_applied_steering) and x now.
  const double u = applied_rad_;
  const Eigen::Vector4d& q = config_.control.q_diag;
  double c = q(0) * x(0) * x(0) + q(2) * x(2) * x(2) + config_.control.r * u * u;
  if (!output_mode_) {  // output feedback: the cost on y = (x1, x3) only
    c += q(1) * x(1) * x(1) + q(3) * x(3) * x(3);
  }
  return c;
}

// The guarded trial (gain_trial.hpp): only on ticks of autonomous lane keeping in the trial's
// speed bin does the trial gain drive and is it watched; a breach ends it before this tick's
// gain is chosen, so the previous gain drives this very tick.
void Controller::trial_step(const ControllerInput& in, TickState& t) noexcept {
  const safety::ManoeuvreOutput& man = out_.manoeuvre;
  const bool holding_lane =
      man.phase == safety::Phase::kKeepLane || man.phase == safety::Phase::kFollowLane;
  t.autonomous_lane_keeping = engagement_.engaged() && !out_.manual && t.faults == 0 &&
                              holding_lane && !man.transitioned() &&
                              t.previous_manoeuvre.target_lane == man.target_lane &&
                              out_.lateral_valid && !out_.platooning;
  out_.stage_cost = out_.lateral_valid ? stage_cost(t.lateral.x) : 0.0;
  out_.on_trial = false;
  BinLearning& unit = bins_[static_cast<std::size_t>(out_.speed_bin)];
  if (!unit.on_trial() || !t.autonomous_lane_keeping || out_.learning_event) {
    return;  // (one learning event per tick: a window result came first)
  }
  BinLearning::Outcome outcome;
  if (unit.observe_trial(t.lateral.x(0), t.lateral.x(2), out_.stage_cost, gains_, &outcome)) {
    if (!outcome.accepted) {
      models_[static_cast<std::size_t>(out_.speed_bin)].valid = false;  // reverted with its gain
    }
    report_learning(out_.speed_bin, outcome, in.now_us);
    out_.trial_ended = true;
    return;
  }
  out_.on_trial = !unit.trial_waiting();  // until the trial starts the previous gain drives
}

Controller::BinModel* Controller::model_slot(int bin, bool finite, double speed_mps) noexcept {
  if (bin < 0 || bin >= bin_count_ || !finite || !(std::isfinite(speed_mps) && speed_mps > 0.0)) {
    return nullptr;
  }
  if (observer_bin_ == bin) {
    observer_.reset();  // a new model starts from the kinematic estimate again
  }
  BinModel& m = models_[static_cast<std::size_t>(bin)];
  m.valid = true;
  m.speed_mps = speed_mps;
  return &m;
}

void Controller::install_model(int bin, const Eigen::Matrix4d& a, const Eigen::Vector4d& b,
                               double speed_mps) noexcept {
  if (BinModel* m = model_slot(bin, a.allFinite() && b.allFinite(), speed_mps)) {
    m->servo = false;
    m->a = a;
    m->b = b;
  }
}

void Controller::install_servo_model(int bin, const Eigen::Matrix<double, 5, 5>& f,
                                     const Eigen::Matrix<double, 5, 1>& g,
                                     double speed_mps) noexcept {
  if (BinModel* m = model_slot(bin, f.allFinite() && g.allFinite(), speed_mps)) {
    m->servo = true;
    m->f = f;
    m->g = g;
  }
}

void Controller::window_learning(const ControllerInput& in) noexcept {
  if (config_.control.learn_from != ControlConfig::LearnFrom::kWindow) {
    return;
  }
  BinLearning::Outcome outcome;
  if (const WindowResult* r = in.window_result) {
    if (r->bin >= 0 && r->bin < bin_count_ &&
        bins_[static_cast<std::size_t>(r->bin)].finish_window(*r, gains_, &outcome)) {
      if (r->model_valid && (outcome.trial || outcome.accepted)) {
        if (r->model_servo) {
          install_servo_model(r->bin, r->f_id, r->g_id, r->model_speed_mps);
        } else {
          install_model(r->bin, r->a_id, r->b_id, r->model_speed_mps);
        }
      }
      report_learning(r->bin, outcome, in.now_us);
      return;  // one learning event per tick
    }
  }
  const auto timeout_us =
      static_cast<std::int64_t>(std::llround(config_.control.window_timeout_s * 1e6));
  for (int b = 0; b < bin_count_; ++b) {
    if (bins_[static_cast<std::size_t>(b)].expire_window(in.now_us, timeout_us, gains_, &outcome)) {
      report_learning(b, outcome, in.now_us);
      return;
    }
  }
}

// Data storing and learning (Algorithm 2 / 4, steps 1-4): the previous tick's sample completes
// with this tick's state, and the bin learns once it has enough.
void Controller::store_sample(const ControllerInput& in, const TickState& t) noexcept {
  const int target_lane = out_.manoeuvre.target_lane;
  const auto bin = static_cast<std::size_t>(out_.speed_bin);
  Eigen::Vector4d x_learn = t.lateral.x;
  if (config_.learning_state == Config::LearningState::kSupplied && in.reference_valid &&
      config_.lane.convention == estimation::LateralConvention::kModelYLeft) {
    x_learn = in.reference_x;
    x_learn(0) -= out_.lane_centre_y_m;
  }
  const bool consecutive = pending_.valid && t.collecting && pending_.bin == out_.speed_bin &&
                           pending_.lane == target_lane;
  BinLearning& unit = bins_[bin];
  bool enough = false;
  if (output_mode_ && t.collecting) {
    if (consecutive) {
      // Row k−1 of Algorithm 4's record: u_{k−1} applied, y_{k−1} = (x1, x3) measured.
      enough = unit.add_output_row(pending_.u_rad, Eigen::Vector2d(pending_.x(0), pending_.x(2)));
    } else {
      unit.start_episode();  // rows must be consecutive ticks about one lane centre
    }
  } else if (!output_mode_ && consecutive) {
    enough = unit.add_transition(pending_.x, pending_.u_rad, x_learn);
  }
  if (t.collecting) {
    unit.add_reference_cost(out_.stage_cost);  // the trial's reference: the current gain's cost
  }
  record_window(in, t);
  if (enough) {
    learn_bin(out_.speed_bin, in.now_us);  // Algorithm 2 / 4 once the bin has enough data
  }
  pending_.valid = t.collecting && unit.collecting();
  pending_.bin = out_.speed_bin;
  pending_.lane = target_lane;
  pending_.x = x_learn;
  pending_.u_rad = t.u_rad;  // replaced by set_applied_steering once the shell has written it
}

// The raw window of the collecting bin: one contiguous run of collecting ticks about one lane
// centre (a gap or a change of bin or lane starts a new one); u and v of each tick here, fixes
// and gyro samples as they reach the filter (add_fix, add_imu).
void Controller::record_window(const ControllerInput& in, const TickState& t) noexcept {
  const int bin = out_.speed_bin;
  if (!t.collecting || !bins_[static_cast<std::size_t>(bin)].collecting()) {
    window_.stop();
    return;
  }
  if (!window_.active() || window_.bin() != bin ||
      window_.lane_centre_y_m() != out_.lane_centre_y_m) {
    window_.start(bin, out_.lane_centre_y_m, in.now_us);
  }
  window_.add_steering(in.now_us, t.u_rad);  // replaced by set_applied_steering
  window_.add_speed(in.now_us, out_.pose.speed_mps);
  window_u_pushed_ = true;
}

}  // namespace adpilot::control
