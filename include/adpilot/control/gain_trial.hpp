// The guarded trial of a learned gain (the last acceptance step, after the model checks).
//
// A gain that passed the learner and the model gate (ρ ≤ 0.995 on the nominal, and with the raw
// window also on the identified model) is still only a prediction: the model may be wrong. So
// it first drives lane keeping for control.trial.duration_s while this monitor watches, each tick
// the trial gain drives:
//   - the envelope: |x1| ≤ max_offset_m and |x3| ≤ max_heading_rad about the lane centre;
//   - the measured cost: Σ (xᵀQx + uᵀRu) over the trial (the stage cost of eq. (7); with
//     output feedback yᵀQy + uᵀRu on y = (x1, x3), eq. (20)) must stay within cost_factor × the
//     cost the previous gain had per tick (measured while the bin collected its data, exploration
//     included) × the trial's length.
// The trial starts on the first tick the car is inside half the envelope (|x1| ≤ max_offset_m/2,
// |x3| ≤ max_heading_rad/2); until then the previous gain drives (kWaiting) — a car the previous
// gain let drift to the envelope's edge, still moving outward, would breach on the first ticks
// whatever the new gain (measured: 19 of 20 realistic runs of 300 samples with the report's K0).
// A previous gain that does not bring the car back within wait_s (the report's K0 holds x1 with
// ρ = 0.99994) still gets its trial: it starts where the car is, each bound then
// max(bound, |value at the start| + bound/2). wait_s = 0: the trial starts at once against the
// envelope as configured.
// The first breach ends the trial at once — the caller drives the same tick with the previous
// gain — and names the reason; a trial that runs its full length without a breach passes.
// Ticks on which the trial gain does not drive (a lane change, manual driving, a fault, another
// speed bin) neither count nor are watched. Fixed size, no allocation.
#pragma once

#include <cstdint>

#include "adpilot/control/text_buffer.hpp"

namespace adpilot::control {

struct TrialConfig {
  double duration_s = 10.0;      // lane keeping under watch; 0 = no trial (accept at once)
  double max_offset_m = 0.1;     // |x1| bound; (0, lane.width_m / 2)
  double max_heading_rad = 0.2;  // |x3| bound
  double cost_factor = 3.0;      // measured cost ≤ factor × the previous gain's
  // Longest wait for the car to come inside half the envelope before the trial starts; 0 = start
  // at once against the envelope as configured (no wait, no widening).
  double wait_s = 10.0;
};

enum class TrialVerdict : std::uint8_t { kRunning, kWaiting, kPassed, kOffset, kHeading, kCost };
const char* to_string(TrialVerdict v) noexcept;

class GainTrial {
 public:
  // Starts a trial of `ticks` watched ticks (>= 1) against the previous gain's cost per tick,
  // waiting at most `wait_ticks` (config.wait_s in ticks; 0 = no wait) for its start.
  void start(const TrialConfig& config, int ticks, double reference_cost_per_tick,
             int wait_ticks = 0) noexcept;
  void stop() noexcept { active_ = false; }
  bool active() const noexcept { return active_; }

  // One tick the trial gain drives: the state about the lane centre (x1, x3) and the tick's
  // stage cost. Returns kWaiting (not started: the previous gain drives this tick), kRunning,
  // kPassed (the last tick) or the breach; after a breach or kPassed the trial is over. A
  // non-finite input is a breach (kOffset or kCost).
  TrialVerdict observe(double x1_m, double x3_rad, double stage_cost) noexcept;

  int ticks_done() const noexcept { return done_; }
  bool waiting() const noexcept { return active_ && done_ == 0; }
  int ticks_waited() const noexcept { return waited_; }
  int ticks_total() const noexcept { return ticks_; }
  double cost() const noexcept { return cost_; }
  double cost_budget() const noexcept { return budget_; }
  // Why the last trial ended, with the numbers ("|x1| 0.123 m > 0.1 m after 7 of 121 ticks"), or
  // while it waits what for;
  // valid until the next start().
  const char* reason() const noexcept { return reason_.c_str(); }

 private:
  TrialConfig config_;
  bool active_ = false;
  int ticks_ = 0;
  int done_ = 0;
  double cost_ = 0.0;
  double budget_ = 0.0;
  int waited_ = 0;                                   // ticks before the start
  int wait_ticks_ = 0;                               // the most of them
  double offset_limit_ = 0.0, heading_limit_ = 0.0;  // the envelope, set at the start
  TextBuffer<160> reason_;
};

}  // namespace adpilot::control
