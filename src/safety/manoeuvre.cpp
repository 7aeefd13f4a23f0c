// The lane-change manoeuvre state machine (§2.1.2, Fig. 7); see manoeuvre.hpp for the rules.
#include "adpilot/safety/manoeuvre.hpp"

#include <cmath>

namespace adpilot::safety {
namespace {

constexpr std::uint8_t kDrivingTypeLaneChanging = 1;  // Table 1
constexpr std::uint8_t kDrivingTypeLaneFollowing = 2;

std::int64_t to_us(double seconds) noexcept {
  return static_cast<std::int64_t>(std::llround(seconds * 1.0e6));
}

std::string range_message(const std::string& prefix, const char* field, const char* range,
                          double value) {
  return prefix + field + " must be in " + range + ", got " + std::to_string(value);
}

bool in_range(double v, double lo, double hi) noexcept {
  return std::isfinite(v) && v >= lo && v <= hi;
}

}  // namespace

const char* to_string(Phase phase) noexcept {
  switch (phase) {
    case Phase::kKeepLane:
      return "keep_lane";
    case Phase::kWaitForGap:
      return "wait_for_gap";
    case Phase::kChangeLane:
      return "change_lane";
    case Phase::kAbort:
      return "abort";
    case Phase::kFollowLane:
      return "follow_lane";
  }
  return "unknown";
}

const char* to_string(AbortReason reason) noexcept {
  switch (reason) {
    case AbortReason::kNone:
      return "none";
    case AbortReason::kLtGap:
      return "lt_gap";
    case AbortReason::kFtGap:
      return "ft_gap";
    case AbortReason::kLcGap:
      return "lc_gap";
    case AbortReason::kFcGap:
      return "fc_gap";
    case AbortReason::kStaleNeighbours:
      return "stale_neighbours";
    case AbortReason::kOperator:
      return "operator";
    case AbortReason::kFault:
      return "fault";
  }
  return "unknown";
}

const char* to_string(Request request) noexcept {
  switch (request) {
    case Request::kNone:
      return "none";
    case Request::kChangeLeft:
      return "change_left";
    case Request::kChangeRight:
      return "change_right";
    case Request::kCancel:
      return "cancel";
  }
  return "unknown";
}

const char* to_string(RequestOutcome outcome) noexcept {
  switch (outcome) {
    case RequestOutcome::kNone:
      return "none";
    case RequestOutcome::kAccepted:
      return "accepted";
    case RequestOutcome::kWaiting:
      return "waiting";
    case RequestOutcome::kCancelled:
      return "cancelled";
    case RequestOutcome::kRefusedUnsafe:
      return "refused_unsafe";
    case RequestOutcome::kRefusedStale:
      return "refused_stale";
    case RequestOutcome::kRefusedFault:
      return "refused_fault";
    case RequestOutcome::kRefusedNoLane:
      return "refused_no_lane";
    case RequestOutcome::kRefusedBusy:
      return "refused_busy";
    case RequestOutcome::kTimedOut:
      return "timed_out";
  }
  return "unknown";
}

std::string validate(const ManoeuvreConfig& c, const std::string& prefix) {
  if (std::string e = validate(c.gap, prefix); !e.empty()) {
    return e;
  }
  if (c.lane_count < 1 || c.lane_count > 127) {
    return range_message(prefix, "lane_count", "[1, 127]", c.lane_count);
  }
  if (!in_range(c.start_margin_m, 0.0, 100.0)) {
    return range_message(prefix, "start_margin_m", "[0, 100] m", c.start_margin_m);
  }
  if (!in_range(c.converged_x1_m, 0.0, 10.0) || c.converged_x1_m == 0.0) {
    return range_message(prefix, "converged_x1_m", "(0, 10] m", c.converged_x1_m);
  }
  if (!in_range(c.converged_x3_rad, 0.0, 1.57) || c.converged_x3_rad == 0.0) {
    return range_message(prefix, "converged_x3_rad", "(0, 1.57] rad", c.converged_x3_rad);
  }
  if (!in_range(c.dwell_s, 0.0, 60.0)) {
    return range_message(prefix, "dwell_s", "[0, 60] s", c.dwell_s);
  }
  if (!in_range(c.request_wait_s, 0.0, 600.0)) {
    return range_message(prefix, "request_wait_s", "[0, 600] s", c.request_wait_s);
  }
  return {};
}

Manoeuvre::Manoeuvre(const ManoeuvreConfig& config, int lane) noexcept : config_(config) {
  reset(lane);
}

void Manoeuvre::reset(int lane) noexcept {
  if (lane < 0) {
    lane = 0;
  } else if (lane >= config_.lane_count) {
    lane = config_.lane_count - 1;
  }
  phase_ = Phase::kKeepLane;
  resume_phase_ = Phase::kKeepLane;
  origin_lane_ = lane;
  target_lane_ = lane;
  pending_lane_ = -1;
  wait_deadline_us_ = 0;
  converging_ = false;
  converged_since_us_ = 0;
  abort_reason_ = AbortReason::kNone;
  out_ = ManoeuvreOutput{};
  out_.origin_lane = lane;
  out_.target_lane = lane;
}

int Manoeuvre::requested_lane(Request request) const noexcept {
  int lane = -1;
  if (request == Request::kChangeLeft) {
    lane = origin_lane_ + 1;
  } else if (request == Request::kChangeRight) {
    lane = origin_lane_ - 1;
  }
  return lane >= 0 && lane < config_.lane_count ? lane : -1;
}

int Manoeuvre::preview_lane() const noexcept {
  if (origin_lane_ + 1 < config_.lane_count) {
    return origin_lane_ + 1;
  }
  return origin_lane_ - 1;  // -1 on a one-lane road: no LT / FT
}

void Manoeuvre::enter(Phase phase, std::int64_t now_us) noexcept {
  phase_ = phase;
  converging_ = false;
  converged_since_us_ = now_us;
}

bool Manoeuvre::converged_for_dwell(const ManoeuvreInput& in) noexcept {
  const LateralError& e = in.lateral;
  const bool ok = e.valid && e.lane == target_lane_ && std::isfinite(e.x1_m) &&
                  std::isfinite(e.x3_rad) && std::fabs(e.x1_m) <= config_.converged_x1_m &&
                  std::fabs(e.x3_rad) <= config_.converged_x3_rad;
  if (!ok) {
    converging_ = false;
    return false;
  }
  if (!converging_ || in.now_us < converged_since_us_) {
    converging_ = true;
    converged_since_us_ = in.now_us;
  }
  const std::int64_t held_us = in.now_us - converged_since_us_;
  out_.converged_for_s = static_cast<double>(held_us) * 1.0e-6;
  return held_us >= to_us(config_.dwell_s);
}

bool Manoeuvre::clear_to_start() const noexcept {
  const GapStatus& g = out_.gaps;
  return g.safe && !g.any_stale && g.min_margin_m >= config_.start_margin_m;
}

AbortReason Manoeuvre::abort_reason_from_gaps() const noexcept {
  const GapStatus& g = out_.gaps;
  if (!g.ego_valid) {
    return AbortReason::kFault;
  }
  if (g.any_stale) {
    return AbortReason::kStaleNeighbours;
  }
  // The worst violated inequality; LT, FT, LC, FC map to ABORT_LT_GAP .. ABORT_FC_GAP.
  return static_cast<AbortReason>(index(g.min_margin_slot) + 1);
}

RequestOutcome Manoeuvre::refusal_from_gaps() const noexcept {
  return out_.gaps.any_stale ? RequestOutcome::kRefusedStale : RequestOutcome::kRefusedUnsafe;
}

// Ineq. (4) for this tick: LT / FT from the requested lane when idle (or the lane a change would
// go to), from the pending or target lane otherwise. Returns the requested lane (-1: none).
int Manoeuvre::update_gaps(const ManoeuvreInput& in, bool change_req, bool idle) noexcept {
  int req_lane = -1;
  int other_lane = pending_lane_;
  if (idle) {
    req_lane = change_req ? requested_lane(in.request) : -1;
    other_lane = req_lane >= 0 ? req_lane : preview_lane();
  }
  GapInput gi;
  gi.now_us = in.now_us;
  gi.ego_position_m = in.ego_position_m;
  gi.ego_speed_mps = in.ego_speed_mps;
  gi.ego_valid = in.ego_valid;
  gi.list_utime_us = in.neighbours.list_utime_us;
  classify(in.neighbours, in.ego_position_m, origin_lane_, other_lane, gi.slots);
  check_gaps(config_.gap, gi, out_.gaps);
  out_.gaps.current_lane = origin_lane_;
  out_.gaps.target_lane = other_lane;
  return req_lane;
}

// Keeping or following a lane: a change request starts the change when the gaps are clear,
// waits for a gap (manoeuvre.request_wait_s), or is refused.
RequestOutcome Manoeuvre::step_idle(const ManoeuvreInput& in, bool change_req,
                                    int req_lane) noexcept {
  if (!change_req) {
    return RequestOutcome::kNone;
  }
  if (req_lane < 0) {
    return RequestOutcome::kRefusedNoLane;
  }
  if (!out_.gaps.ego_valid) {
    return RequestOutcome::kRefusedFault;
  }
  if (clear_to_start()) {
    pending_lane_ = req_lane;
    target_lane_ = req_lane;
    enter(Phase::kChangeLane, in.now_us);
    return RequestOutcome::kAccepted;
  }
  if (config_.request_wait_s > 0.0) {
    pending_lane_ = req_lane;
    resume_phase_ = phase_;
    wait_deadline_us_ = in.now_us + to_us(config_.request_wait_s);
    enter(Phase::kWaitForGap, in.now_us);
    return RequestOutcome::kWaiting;
  }
  return refusal_from_gaps();
}

// Waiting for a gap: start once it is clear, go back on a cancel or at the deadline.
RequestOutcome Manoeuvre::step_waiting(const ManoeuvreInput& in, bool change_req) noexcept {
  if (in.request == Request::kCancel) {
    pending_lane_ = -1;
    enter(resume_phase_, in.now_us);
    return RequestOutcome::kCancelled;
  }
  RequestOutcome outcome = change_req ? RequestOutcome::kRefusedBusy : RequestOutcome::kNone;
  if (out_.gaps.ego_valid && clear_to_start()) {
    target_lane_ = pending_lane_;
    enter(Phase::kChangeLane, in.now_us);
    outcome = RequestOutcome::kAccepted;
  } else if (in.now_us >= wait_deadline_us_) {
    pending_lane_ = -1;
    enter(resume_phase_, in.now_us);
    outcome = RequestOutcome::kTimedOut;
  }
  return outcome;
}

// Changing lanes: abort to the original lane on a cancel or any violated inequality (4), follow
// the new lane once converged for the dwell time.
RequestOutcome Manoeuvre::step_changing(const ManoeuvreInput& in, bool change_req) noexcept {
  RequestOutcome outcome = change_req ? RequestOutcome::kRefusedBusy : RequestOutcome::kNone;
  AbortReason reason = AbortReason::kNone;
  if (in.request == Request::kCancel) {
    reason = AbortReason::kOperator;
    outcome = RequestOutcome::kCancelled;
  } else if (!out_.gaps.safe) {
    reason = abort_reason_from_gaps();
  }
  if (reason != AbortReason::kNone) {
    abort_reason_ = reason;
    target_lane_ = origin_lane_;  // back to the original lane
    enter(Phase::kAbort, in.now_us);
  } else if (converged_for_dwell(in)) {
    origin_lane_ = target_lane_;
    pending_lane_ = -1;
    enter(Phase::kFollowLane, in.now_us);
  }
  return outcome;
}

// Aborting: back in the original lane once converged for the dwell time.
RequestOutcome Manoeuvre::step_aborting(const ManoeuvreInput& in, bool change_req) noexcept {
  if (converged_for_dwell(in)) {
    pending_lane_ = -1;
    abort_reason_ = AbortReason::kNone;
    enter(config_.follow_after_abort ? Phase::kFollowLane : Phase::kKeepLane, in.now_us);
  }
  return change_req ? RequestOutcome::kRefusedBusy : RequestOutcome::kNone;
}

const ManoeuvreOutput& Manoeuvre::step(const ManoeuvreInput& in) noexcept {
  out_.previous_phase = phase_;
  out_.request_outcome = RequestOutcome::kNone;
  out_.converged_for_s = 0.0;
  const bool change_req = in.request == Request::kChangeLeft || in.request == Request::kChangeRight;
  const bool idle = phase_ == Phase::kKeepLane || phase_ == Phase::kFollowLane;
  const int req_lane = update_gaps(in, change_req, idle);  // ineq. (4), every tick, every phase

  RequestOutcome outcome = RequestOutcome::kNone;
  switch (phase_) {
    case Phase::kKeepLane:
    case Phase::kFollowLane:
      outcome = step_idle(in, change_req, req_lane);
      break;
    case Phase::kWaitForGap:
      outcome = step_waiting(in, change_req);
      break;
    case Phase::kChangeLane:
      outcome = step_changing(in, change_req);
      break;
    case Phase::kAbort:
      outcome = step_aborting(in, change_req);
      break;
  }

  out_.utime_us = in.now_us;
  out_.phase = phase_;
  out_.origin_lane = origin_lane_;
  out_.target_lane = target_lane_;
  out_.driving_type =
      phase_ == Phase::kFollowLane ? kDrivingTypeLaneFollowing : kDrivingTypeLaneChanging;
  out_.abort_reason = phase_ == Phase::kAbort ? abort_reason_ : AbortReason::kNone;
  out_.request_outcome = outcome;
  // The abort's target point: a safe distance behind the leader of the original lane.
  const SlotStatus& lc = out_.gaps.slot(Slot::kLC);
  out_.target_point_valid =
      phase_ == Phase::kAbort && (lc.state == SlotState::kSafe || lc.state == SlotState::kUnsafe);
  out_.target_point_m = out_.target_point_valid ? lc.position_m - lc.safe_distance_m : 0.0;
  return out_;
}

}  // namespace adpilot::safety
