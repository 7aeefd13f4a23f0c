// Joystick / wheel input for manual driving: raw change events → a mapped state with a deadman.
// OS-free (the Linux js backend is hal/linux/joystick_device.hpp). Failure policy (runtime.md §6):
// the device only reports changes, so loss is detected from device errors, not event gaps; manual
// commands are zero unless the manual (deadman) button is held after a fresh press made since the
// device (re)appeared, with the throttle near neutral at that press.
#pragma once

#include <cstdint>
#include <string>

namespace adpilot::hal {

// One change of an axis or button, as the Linux js API and evdev report them.
struct JoystickEvent {
  enum class Kind : std::uint8_t { kAxis, kButton };
  Kind kind = Kind::kAxis;
  std::uint8_t number = 0;  // axis or button index
  std::int16_t value = 0;   // axis −32767…32767; button 0 = released, 1 = pressed
  bool initial = false;     // synthetic "current state" event sent right after open (JS_EVENT_INIT)
};

// Which axis / button does what. Indices are those `jstest /dev/input/js0` shows.
struct JoystickMapping {
  static constexpr int kMaxAxes = 32;
  static constexpr int kMaxButtons = 32;

  int steering_axis = 0;
  bool invert_steering = false;  // mapped steering: + = right
  int throttle_axis = 1;
  bool invert_throttle = true;  // js sticks report "up" as negative; mapped throttle: + = forward
  double deadzone = 0.08;       // fraction of full scale around centre treated as 0, [0, 0.5)
  // Engage threshold: the manual button only engages while |throttle| <= this fraction.
  double engage_max_throttle = 0.1;
  int manual_button = 4;             // deadman: hold to drive manually (LB on an Xbox-style pad)
  int engage_autonomous_button = 0;  // press edge: request autonomous mode
  int reverse_button = 2;            // hold: throttle drives backwards
  int estop_button = 1;              // press: emergency stop (also blocks manual commands)
  int change_left_button = 3;        // press edge: request a lane change to the left (Y)
  int change_right_button = 5;       // press edge: request a lane change to the right (RB)

  // Empty when valid, else one sentence naming the bad field. Allocates (setup only).
  std::string validate() const;
};

struct JoystickState {
  bool connected = false;
  // Manual commands are live (deadman held after a fresh, accepted press; no e-stop held).
  bool manual_active = false;
  double steering = 0.0;  // [−1, 1], + = right; 0 unless manual_active
  double throttle =
      0.0;  // [−1, 1], + = forward, − = reverse (reverse held); 0 unless manual_active
  double steering_axis = 0.0;  // mapped axis values whatever the deadman says (display)
  double throttle_axis = 0.0;
  bool manual_held = false, reverse_held = false, estop_held = false, engage_held = false;
  // Press-edge counters (not from initial-state events): consumers polling slower than the
  // events compare them with the previous value to see presses they would otherwise miss.
  std::uint32_t engage_presses = 0, manual_presses = 0, estop_presses = 0;
  std::uint32_t change_left_presses = 0, change_right_presses = 0;
  std::uint32_t engage_refused = 0;  // manual presses ignored because the throttle was not neutral
  std::uint64_t events = 0;
  std::uint64_t disconnects = 0;
  std::int64_t last_event_utime_us = 0;
};

// Applies events to a JoystickState by a mapping. Pure, no allocation, real-time safe.
class JoystickMapper {
 public:
  explicit JoystickMapper(const JoystickMapping& mapping) noexcept : mapping_(mapping) {}

  // The device (re)appeared: state cleared, deadman disarmed until a fresh press.
  void on_connect() noexcept;
  // The device vanished: manual commands stop at once (steering/throttle 0).
  void on_disconnect() noexcept;
  void apply(const JoystickEvent& event, std::int64_t utime_us) noexcept;

  const JoystickState& state() const noexcept { return state_; }
  const JoystickMapping& mapping() const noexcept { return mapping_; }

  // Axis raw value → [−1, 1] with the dead zone removed and the rest rescaled. Pure.
  static double normalise_axis(std::int16_t raw, double deadzone, bool invert) noexcept;

 private:
  void update_outputs() noexcept;

  JoystickMapping mapping_;
  JoystickState state_;
  bool armed_ = false;  // a fresh manual press was accepted and the button is still held
};

}  // namespace adpilot::hal
