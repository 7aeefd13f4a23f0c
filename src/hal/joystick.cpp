// Joystick mapping and deadman logic.
#include "adpilot/hal/joystick.hpp"

#include <cmath>

namespace adpilot::hal {

std::string JoystickMapping::validate() const {
  auto axis_ok = [](int a) { return a >= 0 && a < kMaxAxes; };
  auto button_ok = [](int b) { return b >= 0 && b < kMaxButtons; };
  if (!axis_ok(steering_axis) || !axis_ok(throttle_axis)) {
    return "joystick axes must be in 0.." + std::to_string(kMaxAxes - 1);
  }
  if (steering_axis == throttle_axis) {
    return "joystick steering and throttle axes must differ";
  }
  const int buttons[] = {manual_button, engage_autonomous_button, reverse_button,
                         estop_button,  change_left_button,       change_right_button};
  for (int i = 0; i < 6; ++i) {
    if (!button_ok(buttons[i])) {
      return "joystick buttons must be in 0.." + std::to_string(kMaxButtons - 1);
    }
    for (int j = 0; j < i; ++j) {
      if (buttons[i] == buttons[j]) {
        return "joystick buttons (manual, engage, reverse, e-stop, change left/right) must all "
               "differ";
      }
    }
  }
  if (!(deadzone >= 0.0 && deadzone < 0.5)) {
    return "joystick deadzone must be in [0, 0.5)";
  }
  if (!(engage_max_throttle >= 0.0 && engage_max_throttle <= 1.0)) {
    return "joystick engage_max_throttle must be in [0, 1]";
  }
  return {};
}

double JoystickMapper::normalise_axis(std::int16_t raw, double deadzone, bool invert) noexcept {
  double v = static_cast<double>(raw) / 32767.0;
  v = v > 1.0 ? 1.0 : (v < -1.0 ? -1.0 : v);
  if (invert) {
    v = -v;
  }
  const double mag = std::fabs(v);
  if (mag <= deadzone) {
    return 0.0;
  }
  const double scaled = (mag - deadzone) / (1.0 - deadzone);
  return v < 0 ? -scaled : scaled;
}

void JoystickMapper::on_connect() noexcept {
  const auto disconnects = state_.disconnects;
  const auto events = state_.events;
  state_ = JoystickState{};
  state_.connected = true;
  state_.disconnects = disconnects;
  state_.events = events;
  armed_ = false;
}

void JoystickMapper::on_disconnect() noexcept {
  if (state_.connected) {
    ++state_.disconnects;
  }
  state_.connected = false;
  state_.manual_held = state_.reverse_held = state_.estop_held = state_.engage_held = false;
  state_.steering_axis = state_.throttle_axis = 0.0;
  armed_ = false;
  update_outputs();
}

void JoystickMapper::apply(const JoystickEvent& e, std::int64_t utime_us) noexcept {
  ++state_.events;
  state_.last_event_utime_us = utime_us;
  if (e.kind == JoystickEvent::Kind::kAxis) {
    if (e.number == mapping_.steering_axis) {
      state_.steering_axis = normalise_axis(e.value, mapping_.deadzone, mapping_.invert_steering);
    } else if (e.number == mapping_.throttle_axis) {
      state_.throttle_axis = normalise_axis(e.value, mapping_.deadzone, mapping_.invert_throttle);
    }
  } else {
    const bool pressed = e.value != 0;
    const bool edge = pressed && !e.initial;  // initial-state events are never presses
    if (e.number == mapping_.manual_button) {
      state_.manual_held = pressed;
      if (!pressed) {
        armed_ = false;
      } else if (edge) {
        ++state_.manual_presses;
        if (std::fabs(state_.throttle_axis) <= mapping_.engage_max_throttle) {
          armed_ = true;
        } else {
          ++state_.engage_refused;
        }
      }
    } else if (e.number == mapping_.engage_autonomous_button) {
      state_.engage_held = pressed;
      state_.engage_presses += edge ? 1 : 0;
    } else if (e.number == mapping_.reverse_button) {
      state_.reverse_held = pressed;
    } else if (e.number == mapping_.change_left_button) {
      state_.change_left_presses += edge ? 1 : 0;
    } else if (e.number == mapping_.change_right_button) {
      state_.change_right_presses += edge ? 1 : 0;
    } else if (e.number == mapping_.estop_button) {
      state_.estop_held = pressed;
      if (edge) {
        ++state_.estop_presses;
        armed_ = false;  // after an e-stop the deadman must be pressed again
      } else if (pressed) {
        armed_ = false;  // e-stop already held when the device appeared
      }
    }
  }
  update_outputs();
}

void JoystickMapper::update_outputs() noexcept {
  state_.manual_active = state_.connected && armed_ && state_.manual_held && !state_.estop_held;
  if (!state_.manual_active) {
    state_.steering = 0.0;
    state_.throttle = 0.0;
    return;
  }
  state_.steering = state_.steering_axis;
  const double forward = state_.throttle_axis > 0.0 ? state_.throttle_axis : 0.0;
  state_.throttle = state_.reverse_held ? -forward : forward;
}

}  // namespace adpilot::hal
