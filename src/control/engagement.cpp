// The operator rules (control/engagement.hpp).
#include "adpilot/control/engagement.hpp"

#include "adpilot/control/controller.hpp"

namespace adpilot::control {

safety::Request Engagement::update(const OperatorInput& op, std::uint32_t faults,
                                   std::int64_t now_us) noexcept {
  bool engage = op.engage;
  bool disengage = op.disengage;
  safety::Request joystick_request = safety::Request::kNone;
  if (const JoystickInput* js = op.joystick) {
    if (joystick_seen_) {
      engage = engage || js->engage_presses != last_engage_presses_;
      disengage = disengage || js->estop_presses != last_estop_presses_;
      if (js->change_left_presses != last_left_presses_) {
        joystick_request = safety::Request::kChangeLeft;
      } else if (js->change_right_presses != last_right_presses_) {
        joystick_request = safety::Request::kChangeRight;
      }
    }
    disengage = disengage || js->estop_held;
    last_engage_presses_ = js->engage_presses;
    last_estop_presses_ = js->estop_presses;
    last_left_presses_ = js->change_left_presses;
    last_right_presses_ = js->change_right_presses;
    joystick_seen_ = true;
  }
  if (faults != 0) {
    faults_clear_since_us_ = -1;
  } else if (faults_clear_since_us_ < 0) {
    faults_clear_since_us_ = now_us;
  }
  if (disengage) {
    require_operator();  // the operator took over: only an explicit ENGAGE resumes
    return joystick_request;
  }
  refused_faults_ = 0;
  if (faults != 0) {
    engaged_ = false;
    if (engage) {
      refused_faults_ = faults;  // the pre-arm checks: every fault must clear first
    }
    return joystick_request;
  }
  if (engage) {
    engaged_ = true;
    auto_engage_ = engage_on_start_;
  } else if (!engaged_ && auto_engage_ && faults_clear_since_us_ >= 0 &&
             now_us - faults_clear_since_us_ >= kAutoReengageUs) {
    engaged_ = true;
  }
  return joystick_request;
}

}  // namespace adpilot::control
