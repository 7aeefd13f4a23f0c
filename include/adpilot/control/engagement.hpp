// The operator rules: whether the controller drives (engaged) or holds neutral.
// - DISENGAGE or STOP (operator command, the joystick's e-stop press or hold) disengages at once,
//   and from then on only an explicit ENGAGE resumes (no automatic re-engage);
// - any fault disengages; re-engaging needs an ENGAGE (command or the joystick's engage press)
//   after every fault has cleared, or — with safety.engage_on_start and no operator take-over —
//   happens by itself once the faults have been clear for kAutoReengageUs;
// - an ENGAGE while any fault is active is refused, not remembered (the car does not engage by
//   itself later when the fault clears); refused_faults() names the faults that refused it;
// - require_operator() (a filter re-initialisation, the depth rules' emergency stop) is an
//   operator take-over: only an ENGAGE resumes.
// The joystick reports press counters; a change from the previous tick is a press (the first
// state seen only sets the reference, so a pad plugged in mid-run presses nothing).
#pragma once

#include <cstdint>

#include "adpilot/safety/manoeuvre.hpp"

namespace adpilot::control {

struct JoystickInput;
struct OperatorInput;

class Engagement {
 public:
  static constexpr std::int64_t kAutoReengageUs = 1'000'000;

  explicit Engagement(bool engage_on_start) noexcept
      : engage_on_start_(engage_on_start), auto_engage_(engage_on_start) {}

  // One tick: the operator's edges and the active fault bits (0 = none) at monotonic now_us.
  // Returns the joystick's lane-change press of this tick (kNone without one). RT-safe.
  safety::Request update(const OperatorInput& op, std::uint32_t faults,
                         std::int64_t now_us) noexcept;
  // Disengage; only an explicit ENGAGE resumes.
  void require_operator() noexcept {
    engaged_ = false;
    auto_engage_ = false;
  }
  bool engaged() const noexcept { return engaged_; }
  // The fault bits that refused this tick's ENGAGE (command or joystick press); 0 when there was
  // no ENGAGE or it was taken.
  std::uint32_t refused_faults() const noexcept { return refused_faults_; }

 private:
  bool engage_on_start_;
  bool auto_engage_;
  bool engaged_ = false;
  std::uint32_t refused_faults_ = 0;
  std::int64_t faults_clear_since_us_ = -1;
  bool joystick_seen_ = false;
  std::uint32_t last_engage_presses_ = 0;
  std::uint32_t last_estop_presses_ = 0;
  std::uint32_t last_left_presses_ = 0, last_right_presses_ = 0;
};

}  // namespace adpilot::control
