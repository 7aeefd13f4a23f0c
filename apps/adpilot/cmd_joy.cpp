// adpilot joy: bench tool for the manual-driving joystick — prints the mapped state (steering,
// throttle, deadman, e-stop, engage) whenever it changes, through the same mapping and deadman
// the daemon uses; survives unplug / replug.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/hal/linux/joystick_device.hpp"
#include "adpilot/hal/linux/serial_port.hpp"  // monotonic_now_us
#include "adpilot/json.hpp"
#include "adpilot/stop_signal.hpp"

namespace adpilot::cli {
namespace {

int index_option(const ArgParser& p, const std::string& name, int fallback, int limit) {
  const auto v = p.value(name);
  if (!v) {
    return fallback;
  }
  const long i = parse_long(name, *v);
  if (i < 0 || i >= limit) {
    throw UsageError(name + ": " + *v + " is not in 0.." + std::to_string(limit - 1));
  }
  return static_cast<int>(i);
}

std::string state_text(const hal::JoystickState& s, bool as_json) {
  if (as_json) {
    json::Object o;
    o.boolean("connected", s.connected).boolean("manual_active", s.manual_active);
    o.num("steering", s.steering).num("throttle", s.throttle);
    o.num("steering_axis", s.steering_axis).num("throttle_axis", s.throttle_axis);
    o.boolean("manual_held", s.manual_held).boolean("reverse_held", s.reverse_held);
    o.boolean("estop_held", s.estop_held).boolean("engage_held", s.engage_held);
    o.num("engage_presses", s.engage_presses).num("estop_presses", s.estop_presses);
    o.num("engage_refused", s.engage_refused)
        .num("disconnects", static_cast<double>(s.disconnects));
    return o.done();
  }
  char buf[240];
  std::snprintf(buf, sizeof buf,
                "%-12s %-7s steer %+6.3f thr %+6.3f | axes %+6.3f %+6.3f | deadman %d rev %d "
                "estop %d engage %d (presses: engage %u estop %u refused %u)",
                s.connected ? "connected" : "DISCONNECTED", s.manual_active ? "MANUAL" : "idle",
                s.steering, s.throttle, s.steering_axis, s.throttle_axis, s.manual_held,
                s.reverse_held, s.estop_held, s.engage_held, s.engage_presses, s.estop_presses,
                s.engage_refused);
  return buf;
}

// The command line: the device, the mapping (with the defaults in the help), and the run.
ArgParser joy_parser() {
  hal::JoystickMapping defaults;
  ArgParser p("adpilot joy", "[--device /dev/input/js0] [mapping options] [--json]",
              "Prints the mapped joystick state whenever it changes. Manual commands (steering, "
              "throttle) are non-zero only while the manual (deadman) button is held after a "
              "fresh press with the throttle near neutral, and no e-stop is held; unplugging "
              "stops them at once. Axis/button numbers are those jstest shows. Ctrl-C stops.");
  p.add_option("--device", "PATH", "js device (default /dev/input/js0; group input if not 0664)");
  p.add_option("--steer-axis", "N",
               "steering axis (default " + std::to_string(defaults.steering_axis) + ")");
  p.add_option("--throttle-axis", "N",
               "throttle axis (default " + std::to_string(defaults.throttle_axis) + ")");
  p.add_flag("--invert-steering", "negate the steering axis (mapped: + = right)");
  p.add_flag("--no-invert-throttle", "do not negate the throttle axis (default: stick up = +)");
  p.add_option("--deadzone", "F", "dead zone as a fraction of full scale (default 0.08)");
  p.add_option("--manual-button", "N",
               "deadman / manual button (default " + std::to_string(defaults.manual_button) + ")");
  p.add_option("--engage-button", "N",
               "engage-autonomous button (default " +
                   std::to_string(defaults.engage_autonomous_button) + ")");
  p.add_option("--reverse-button", "N",
               "reverse button (default " + std::to_string(defaults.reverse_button) + ")");
  p.add_option("--estop-button", "N",
               "e-stop button (default " + std::to_string(defaults.estop_button) + ")");
  p.add_option("--left-button", "N",
               "lane change left (default " + std::to_string(defaults.change_left_button) + ")");
  p.add_option("--right-button", "N",
               "lane change right (default " + std::to_string(defaults.change_right_button) + ")");
  p.add_flag("--wait", "start even if the device is not there yet (hot-plug)");
  p.add_option("--duration", "S", "stop after S seconds (default: until Ctrl-C)");
  p.add_flag("--json", "one JSON object per state change");
  return p;
}

// The device and the axis and button mapping from the command line, validated.
hal::linux_::JoystickDeviceConfig read_device_config(const ArgParser& p) {
  hal::linux_::JoystickDeviceConfig config;
  config.device_path = p.value("--device").value_or("/dev/input/js0");
  auto& m = config.mapping;
  m.steering_axis = index_option(p, "--steer-axis", m.steering_axis, m.kMaxAxes);
  m.throttle_axis = index_option(p, "--throttle-axis", m.throttle_axis, m.kMaxAxes);
  m.invert_steering = p.has("--invert-steering");
  m.invert_throttle = !p.has("--no-invert-throttle");
  if (const auto d = p.value("--deadzone")) {
    m.deadzone = parse_double("--deadzone", *d);
  }
  m.manual_button = index_option(p, "--manual-button", m.manual_button, m.kMaxButtons);
  m.engage_autonomous_button =
      index_option(p, "--engage-button", m.engage_autonomous_button, m.kMaxButtons);
  m.reverse_button = index_option(p, "--reverse-button", m.reverse_button, m.kMaxButtons);
  m.estop_button = index_option(p, "--estop-button", m.estop_button, m.kMaxButtons);
  m.change_left_button = index_option(p, "--left-button", m.change_left_button, m.kMaxButtons);
  m.change_right_button = index_option(p, "--right-button", m.change_right_button, m.kMaxButtons);
  if (const std::string problem = m.validate(); !problem.empty()) {
    throw UsageError(problem);
  }
  return config;
}

// Polls the joystick and prints its state each time it changes, until a stop signal or
// `duration_s` (<= 0: no limit).
void print_changes(hal::linux_::JoystickDevice& joy, double duration_s, bool as_json) {
  install_stop_signals();
  const std::int64_t start_us = hal::linux_::monotonic_now_us();
  std::string last;
  while (!stop_requested()) {
    if (duration_s > 0 &&
        hal::linux_::monotonic_now_us() - start_us > static_cast<std::int64_t>(duration_s * 1e6)) {
      break;
    }
    const std::string text = state_text(joy.poll(100), as_json);
    if (text != last) {
      std::cout << text << std::endl;
      last = text;
    }
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

// adpilot joy: opens the joystick (or waits for it) and prints its state changes.
int run_joy(const std::vector<std::string>& args) {
  ArgParser p = joy_parser();
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals().front() + "'");
  }
  hal::linux_::JoystickDeviceConfig config = read_device_config(p);
  double duration_s = -1.0;
  if (const auto d = p.value("--duration")) {
    duration_s = parse_double("--duration", *d);
    if (duration_s <= 0.0) {
      throw UsageError("--duration must be > 0 seconds");
    }
  }
  config.require_present = !p.has("--wait");
  const bool as_json = p.has("--json");

  hal::linux_::JoystickDevice joy(config);  // throws a clear error (missing, group input, ...)
  if (joy.is_open()) {
    std::cerr << "adpilot joy: " << config.device_path << " '" << joy.name() << "' (" << joy.axes()
              << " axes, " << joy.buttons() << " buttons)\n";
  } else {
    std::cerr << "adpilot joy: waiting for " << config.device_path << "\n";
  }
  print_changes(joy, duration_s, as_json);
  return 0;
}

const Registration kReg{"joy", "print the mapped joystick state (deadman, e-stop, axes)", &run_joy};

}  // namespace
}  // namespace adpilot::cli
