// The lane-change manoeuvre state machine of the report's §2.1.2 and Fig. 7: keep the lane →
// (a request, and inequalities (4) hold) change lane → (converged for a dwell time) follow the
// target lane at driving type 2. Unsafe during the change → abort: back to the original lane,
// with the target point TP at a safe distance behind LC ("TP is chosen at a safe distance from
// the leader in the original lane"). The gap checker runs on every tick, in every phase.
//
// Decisions the report leaves open, taken here:
// - All four inequalities of (4) apply both to start a change and during it (the report: "If the
//   above inequalities are violated at any time instant during the lane changing, the AV
//   maneuvers back to the original lane"), so a closing LC or FC also aborts the change.
// - Hysteresis: a change starts only when every present margin is >= start_margin_m; once
//   running it aborts as soon as any margin is < 0 or any data is stale (no debounce: safety
//   first). A gap right at the limit therefore cannot start a change that aborts next tick.
// - "Converged": the lateral error state x (eq. 3) is measured to the centre line of the lane
//   the machine currently targets (LateralError::lane must say so), and |x1| <= converged_x1_m
//   and |x3| <= converged_x3_rad hold continuously for dwell_s. On the tick the target lane
//   changes the estimator still reports against the old lane, so that tick never counts.
// - Abort: the target lane becomes the original lane again; TP = x_LC - S_LC, updated every
//   tick (no TP when LC is absent or stale). Converged back in the original lane for dwell_s →
//   keep lane there (or follow, with follow_after_abort). An abort is never undone by the gap
//   reopening: a new request is needed.
// - Requests are one-tick events (LCM command, joystick edge or config schedule). Left = lane + 1
//   (lane 0 is the rightmost, as in neighbour_t). Accepted in keep and follow; with
//   request_wait_s > 0 an unsafe request waits up to that long for the gap (DECISION_WAIT),
//   otherwise it is refused on the spot. Requests during a change, a wait or an abort are
//   refused (kBusy). Cancel ends a wait, or aborts a change (ABORT_OPERATOR).
// - An invalid ego estimate is a fault: it refuses requests and aborts a change (ABORT_FAULT);
//   the daemon's failsafe handles the outputs.
// - Driving types (Table 1): 1 (lane changing) in keep, wait, change and abort — the report's
//   lane-changing program also holds the lane while it learns — and 2 (lane following) after a
//   completed change. In keep, follow and wait the current lane's safety (LC/FC) is reported in
//   gaps.current_lane_safe for the speed controller (e.g. the AV closing on a slower LC).
// - Slots: LC/FC describe the origin lane. LT/FT describe the lane being changed to (or aborted
//   from); in keep/follow with no request they preview the adjacent lane to the left if there is
//   one, else the right one, so telemetry always shows the other lane's gaps.
//
// step() is real-time safe: no allocation, no exceptions, no I/O.
#pragma once

#include <cstdint>
#include <string>

#include "adpilot/safety/gap_checker.hpp"

namespace adpilot::safety {

// Values equal gap_status_t's DECISION_*.
enum class Phase : std::uint8_t {
  kKeepLane = 0,    // DECISION_KEEP
  kWaitForGap = 1,  // DECISION_WAIT
  kChangeLane = 2,  // DECISION_CHANGE
  kAbort = 3,       // DECISION_ABORT
  kFollowLane = 4,  // DECISION_DONE
};
const char* to_string(Phase phase) noexcept;

// Values equal gap_status_t's ABORT_*.
enum class AbortReason : std::uint8_t {
  kNone = 0,
  kLtGap = 1,
  kFtGap = 2,
  kLcGap = 3,
  kFcGap = 4,
  kStaleNeighbours = 5,
  kOperator = 6,
  kFault = 7,
};
const char* to_string(AbortReason reason) noexcept;

enum class Request : std::uint8_t { kNone, kChangeLeft, kChangeRight, kCancel };
const char* to_string(Request request) noexcept;

// What became of this tick's request.
enum class RequestOutcome : std::uint8_t {
  kNone,           // no request, or cancel with nothing to cancel
  kAccepted,       // the change started
  kWaiting,        // unsafe now; waiting for the gap (request_wait_s > 0)
  kCancelled,      // cancel ended a wait or aborted a change
  kRefusedUnsafe,  // an inequality of (4) fails (or a margin is below start_margin_m)
  kRefusedStale,   // neighbour data stale
  kRefusedFault,   // ego estimate invalid
  kRefusedNoLane,  // no lane on that side
  kRefusedBusy,    // a wait, change or abort is running
  kTimedOut,       // a wait ran out (reported on the tick it ends)
};
const char* to_string(RequestOutcome outcome) noexcept;

struct ManoeuvreConfig {
  GapConfig gap;
  int lane_count = 2;               // lanes 0 .. lane_count-1; [1, 127]
  double start_margin_m = 0.05;     // extra margin over S_i to start; [0, 100] m
  double converged_x1_m = 0.03;     // |x1| bound; (0, 10] m (lane width 0.3 m)
  double converged_x3_rad = 0.05;   // |x3| bound; (0, 1.57] rad
  double dwell_s = 0.5;             // time converged before done; [0, 60] s
  double request_wait_s = 0.0;      // how long a request waits for a gap; [0, 600] s; 0 = refuse
  bool follow_after_abort = false;  // after an abort: follow (type 2) rather than keep (type 1)
};

// Empty when valid, else a message naming the first offending field and its allowed range.
// Not real-time: call at start-up.
std::string validate(const ManoeuvreConfig& config, const std::string& prefix = "safety.");

// The estimator's lateral error state (eq. 3), with the lane whose centre line it refers to.
struct LateralError {
  bool valid = false;
  int lane = -1;
  double x1_m = 0.0;    // lateral offset from the lane centre line
  double x3_rad = 0.0;  // heading error
};

struct ManoeuvreInput {
  std::int64_t now_us = 0;  // tick time, same clock as the neighbour utimes
  double ego_position_m = 0.0;
  double ego_speed_mps = 0.0;
  bool ego_valid = false;
  LateralError lateral;
  Request request = Request::kNone;
  NeighbourTable neighbours;
};

struct ManoeuvreOutput {
  std::int64_t utime_us = 0;
  Phase phase = Phase::kKeepLane;
  Phase previous_phase = Phase::kKeepLane;  // phase before this tick
  // After this tick's transition, for the controller and estimator of the next tick. The lanes
  // the gaps were evaluated for this tick are gaps.current_lane / gaps.target_lane.
  int origin_lane = 0;            // the "current lane" of (4): the lane the manoeuvre starts from
  int target_lane = 0;            // the lane whose centre line the controller tracks
  std::uint8_t driving_type = 1;  // Table 1: 1 lane changing, 2 lane following
  AbortReason abort_reason = AbortReason::kNone;  // kNone unless phase == kAbort
  RequestOutcome request_outcome = RequestOutcome::kNone;
  bool target_point_valid = false;
  double target_point_m = 0.0;   // TP along the road (abort: x_LC - S_LC)
  double converged_for_s = 0.0;  // time the convergence condition has held (change / abort)
  GapStatus gaps;

  bool transitioned() const noexcept { return phase != previous_phase; }
};

class Manoeuvre {
 public:
  // `config` must have passed validate(); `lane` is the lane the car starts in.
  Manoeuvre(const ManoeuvreConfig& config, int lane) noexcept;

  // One tick: classify neighbours, check (4), advance the phase. Real-time safe.
  const ManoeuvreOutput& step(const ManoeuvreInput& input) noexcept;

  // Back to keep lane in `lane` (e.g. after a manual override). Not during a tick.
  void reset(int lane) noexcept;

  Phase phase() const noexcept { return phase_; }
  int origin_lane() const noexcept { return origin_lane_; }
  int target_lane() const noexcept { return target_lane_; }
  const ManoeuvreOutput& output() const noexcept { return out_; }
  const ManoeuvreConfig& config() const noexcept { return config_; }

 private:
  int requested_lane(Request request) const noexcept;
  int preview_lane() const noexcept;
  void enter(Phase phase, std::int64_t now_us) noexcept;
  // The steps of step(): the gaps, then the current phase's rules.
  int update_gaps(const ManoeuvreInput& input, bool change_req, bool idle) noexcept;
  RequestOutcome step_idle(const ManoeuvreInput& input, bool change_req, int req_lane) noexcept;
  RequestOutcome step_waiting(const ManoeuvreInput& input, bool change_req) noexcept;
  RequestOutcome step_changing(const ManoeuvreInput& input, bool change_req) noexcept;
  RequestOutcome step_aborting(const ManoeuvreInput& input, bool change_req) noexcept;
  bool converged_for_dwell(const ManoeuvreInput& input) noexcept;
  bool clear_to_start() const noexcept;
  AbortReason abort_reason_from_gaps() const noexcept;
  RequestOutcome refusal_from_gaps() const noexcept;

  ManoeuvreConfig config_;
  Phase phase_ = Phase::kKeepLane;
  Phase resume_phase_ = Phase::kKeepLane;  // where a wait returns to
  int origin_lane_ = 0;
  int target_lane_ = 0;
  int pending_lane_ = -1;  // the lane a wait / change / abort is about
  std::int64_t wait_deadline_us_ = 0;
  bool converging_ = false;
  std::int64_t converged_since_us_ = 0;
  AbortReason abort_reason_ = AbortReason::kNone;
  ManoeuvreOutput out_;
};

}  // namespace adpilot::safety
