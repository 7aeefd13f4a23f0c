// The guarded trial of a learned gain (control/gain_trial.hpp).
#include "adpilot/control/gain_trial.hpp"

#include <cmath>

namespace adpilot::control {

const char* to_string(TrialVerdict v) noexcept {
  switch (v) {
    case TrialVerdict::kRunning:
      return "running";
    case TrialVerdict::kWaiting:
      return "waiting";
    case TrialVerdict::kPassed:
      return "passed";
    case TrialVerdict::kOffset:
      return "lateral offset";
    case TrialVerdict::kHeading:
      return "heading";
    case TrialVerdict::kCost:
      return "cost";
  }
  return "?";
}

void GainTrial::start(const TrialConfig& config, int ticks, double reference_cost_per_tick,
                      int wait_ticks) noexcept {
  config_ = config;
  active_ = true;
  ticks_ = ticks < 1 ? 1 : ticks;
  done_ = 0;
  cost_ = 0.0;
  waited_ = 0;
  wait_ticks_ = wait_ticks < 0 ? 0 : wait_ticks;
  offset_limit_ = config.max_offset_m;
  heading_limit_ = config.max_heading_rad;
  budget_ = config.cost_factor * reference_cost_per_tick * static_cast<double>(ticks_);
  reason_.clear();
}

TrialVerdict GainTrial::observe(double x1_m, double x3_rad, double stage_cost) noexcept {
  if (!active_) {
    return TrialVerdict::kRunning;
  }
  const bool outside_half = std::abs(x1_m) > 0.5 * config_.max_offset_m ||
                            std::abs(x3_rad) > 0.5 * config_.max_heading_rad;
  if (done_ == 0 && outside_half && waited_ < wait_ticks_) {
    // Not started yet: the previous gain drives until the car is inside half the envelope.
    ++waited_;
    reason_.clear();
    reason_.text("waiting for |x1| <= ").number(0.5 * config_.max_offset_m).text(" m and |x3| <= ");
    reason_.number(0.5 * config_.max_heading_rad).text(" rad (|x1| ").number(std::abs(x1_m));
    reason_.text(" m, |x3| ").number(std::abs(x3_rad)).text(" rad)");
    return TrialVerdict::kWaiting;
  }
  if (done_ == 0 && wait_ticks_ > 0) {
    // Started: inside half the envelope, or after the wait wherever the car is, the envelope
    // then reaching half of itself beyond the start.
    offset_limit_ = std::fmax(config_.max_offset_m, std::abs(x1_m) + 0.5 * config_.max_offset_m);
    heading_limit_ =
        std::fmax(config_.max_heading_rad, std::abs(x3_rad) + 0.5 * config_.max_heading_rad);
  }
  ++done_;
  cost_ += stage_cost;
  TrialVerdict v = TrialVerdict::kRunning;
  const auto after = [this] {
    reason_.text(" after ").integer(done_).text(" of ").integer(ticks_).text(" ticks");
  };
  if (done_ == 1) {
    reason_.clear();  // the waiting text
  }
  if (!(std::abs(x1_m) <= offset_limit_)) {
    v = TrialVerdict::kOffset;
    reason_.text("|x1| ").number(std::abs(x1_m)).text(" m > ").number(offset_limit_);
    reason_.text(" m");
    after();
  } else if (!(std::abs(x3_rad) <= heading_limit_)) {
    v = TrialVerdict::kHeading;
    reason_.text("|x3| ").number(std::abs(x3_rad)).text(" rad > ");
    reason_.number(heading_limit_).text(" rad");
    after();
  } else if (!(cost_ <= budget_)) {
    v = TrialVerdict::kCost;
    reason_.text("measured cost ").number(cost_).text(" > ").number(budget_).text(" (");
    reason_.number(config_.cost_factor).text(" x the previous gain's)");
    after();
  } else if (done_ >= ticks_) {
    v = TrialVerdict::kPassed;
    reason_.integer(done_).text(" ticks, measured cost ").number(cost_).text(" within ");
    reason_.number(budget_);
  }
  if (v != TrialVerdict::kRunning) {
    active_ = false;
  }
  return v;
}

}  // namespace adpilot::control
