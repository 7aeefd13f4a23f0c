// adpilot command: sends one operator_command_t on ADPILOT_COMMAND (or, with --every, the same
// command again and again until a stop signal: the ground station's heartbeat), signed in an
// auth_t envelope (docs/authentication.md) when a fleet key is given.

#include <algorithm>
#include <chrono>
#include <iostream>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <thread>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/stop_signal.hpp"
#include "adpilot/telemetry/auth.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/validate.hpp"

namespace adpilot::cli {
namespace {

std::int64_t wall_utime_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The commands --every may repeat: the heartbeat, and those that only make the car safer (the
// validator's own list: STOP, DISENGAGE).
bool repeatable(const adpilot::operator_command_t& m) {
  return m.command == adpilot::operator_command_t::COMMAND_HEARTBEAT ||
         telemetry::is_safe_command(m);
}

int run(const std::vector<std::string>& args) {
  using C = adpilot::operator_command_t;
  ArgParser p(
      "adpilot command",
      "engage|disengage|stop|left|right|heartbeat|mode=keep|change|follow|learn "
      "--target ID [--every S] [--key-file FILE --sender-id ID [--counter N]] "
      "[--url URL] [--channel NAME]",
      "Sends one operator command to the car with id --target. With --key-file the\n"
      "command is signed (HMAC-SHA256, an auth_t envelope) as --sender-id, with the\n"
      "counter --counter or, by default, the wall clock in microseconds (each sender's\n"
      "counters must increase). adpilotd with telemetry.auth enabled refuses an unsigned\n"
      "ENGAGE, lane change, mode change or heartbeat; STOP and DISENGAGE pass unsigned\n"
      "unless telemetry.auth.accept_unauthenticated_stop is false.\n\n"
      "heartbeat changes nothing but the link's age: with safety.command_timeout_us > 0\n"
      "(the shipped car configuration: 2 s) the car goes to neutral when no command came\n"
      "for that long. Keep one running while the car drives itself:\n"
      "  adpilot command heartbeat --every 0.2 --target ID [--key-file ... --sender-id ...]\n"
      "--every S sends the command every S seconds (0.02 to 10) until SIGINT/SIGTERM, each\n"
      "with a new utime and a counter and seq one higher than the last: heartbeat, stop and\n"
      "disengage only (a repeated engage or lane change would undo an operator's stop).");
  p.add_option("--target", "ID", "target_vehicle_id (telemetry.limits.own_vehicle_id of the car)");
  p.add_option("--key-file", "FILE", "fleet key: 64 hex digits or 32 bytes, mode 0600 or 0400");
  p.add_option("--sender-id", "ID", "this station's id, one of telemetry.auth.sender_ids");
  p.add_option("--counter", "N", "envelope counter (default: wall clock, microseconds)");
  p.add_option("--seq", "N", "operator_command_t.seq (default: the counter or 0)");
  p.add_option("--url", "URL", "LCM URL (default udpm://239.255.76.67:7667?ttl=0)");
  p.add_option("--channel", "NAME", "channel (default ADPILOT_COMMAND)");
  p.add_option("--every", "S", "send again every S seconds until a stop signal (0.02 to 10)");
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1) {
    throw UsageError(
        "give exactly one command: engage, disengage, stop, left, right, heartbeat, mode=...");
  }
  const std::map<std::string, std::pair<std::int8_t, std::int8_t>> codes = {
      {"engage", {C::COMMAND_ENGAGE, 0}},
      {"disengage", {C::COMMAND_DISENGAGE, 0}},
      {"stop", {C::COMMAND_STOP, 0}},
      {"left", {C::COMMAND_LANE_CHANGE_LEFT, 0}},
      {"right", {C::COMMAND_LANE_CHANGE_RIGHT, 0}},
      {"heartbeat", {C::COMMAND_HEARTBEAT, 0}},
      {"mode=keep", {C::COMMAND_SET_MODE, C::MODE_LANE_KEEP}},
      {"mode=change", {C::COMMAND_SET_MODE, C::MODE_LANE_CHANGE}},
      {"mode=follow", {C::COMMAND_SET_MODE, C::MODE_FOLLOW}},
      {"mode=learn", {C::COMMAND_SET_MODE, C::MODE_LEARN}}};
  const auto code = codes.find(p.positionals()[0]);
  if (code == codes.end()) {
    throw UsageError("unknown command '" + p.positionals()[0] +
                     "'; allowed: engage, disengage, stop, left, right, heartbeat, "
                     "mode=keep|change|follow|learn");
  }
  if (!p.has("--target")) {
    throw UsageError("--target ID is required");
  }
  const bool sign = p.has("--key-file");
  if (sign != p.has("--sender-id")) {
    throw UsageError("--key-file and --sender-id go together");
  }
  double every_s = 0.0;
  if (auto v = p.value("--every")) {
    every_s = parse_double("--every", *v);
    if (!(every_s >= 0.02 && every_s <= 10.0)) {
      throw UsageError("--every: between 0.02 and 10 seconds, not " + *v);
    }
    // A repeated ENGAGE, lane change or mode change would undo an operator's STOP or e-stop
    // within one period: only what keeps the link alive or makes the car safer repeats.
    C probe{};
    probe.command = code->second.first;
    if (!repeatable(probe)) {
      throw UsageError("--every repeats only heartbeat, stop or disengage, not '" +
                       p.positionals()[0] + "' (a repeated " + p.positionals()[0] +
                       " would undo an operator's stop)");
    }
  }
  C m{};
  m.utime = wall_utime_us();
  m.target_vehicle_id = static_cast<std::int32_t>(parse_long("--target", *p.value("--target")));
  m.command = code->second.first;
  m.mode = code->second.second;
  std::int64_t counter =
      p.has("--counter") ? parse_long("--counter", *p.value("--counter")) : m.utime;
  m.seq = p.has("--seq") ? parse_long("--seq", *p.value("--seq")) : (sign ? counter : 0);
  const std::string channel = p.value("--channel").value_or("ADPILOT_COMMAND");

  lcm::LCM lcm(p.value("--url").value_or(telemetry::kDefaultUrl));
  if (!lcm.good()) {
    std::cerr << "adpilot command: error: LCM could not start (for udpm: is there a multicast "
                 "route?)\n";
    return 1;
  }
  telemetry::FleetKey key{};
  std::int32_t sender = 0;
  if (sign) {
    try {
      key = telemetry::load_key_file(*p.value("--key-file"));
    } catch (const std::exception& e) {
      std::cerr << "adpilot command: error: " << e.what() << "\n";
      return 1;
    }
    sender = static_cast<std::int32_t>(parse_long("--sender-id", *p.value("--sender-id")));
  }
  auto send = [&]() {
    if (sign) {
      const auto data = telemetry::sign_message(key, channel, sender, counter, m);
      return lcm.publish(channel, data.data(), static_cast<unsigned>(data.size())) == 0;
    }
    return lcm.publish(channel, &m) == 0;
  };
  const std::string how =
      sign ? " (signed, counter " + std::to_string(counter) + ")" : std::string(" (unsigned)");
  if (every_s == 0.0) {
    if (!send()) {
      std::cerr << "adpilot command: error: publish failed\n";
      return 1;
    }
    std::cout << "sent " << p.positionals()[0] << " to " << m.target_vehicle_id << " on " << channel
              << how << "\n";
    return 0;
  }
  install_stop_signals();
  std::cout << "sending " << p.positionals()[0] << " to " << m.target_vehicle_id << " on "
            << channel << " every " << every_s << " s" << how << " until Ctrl-C" << std::endl;
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(every_s));
  auto next = std::chrono::steady_clock::now();
  long sent = 0;
  while (!stop_requested()) {
    if (!send()) {
      std::cerr << "adpilot command: error: publish failed after " << sent << " messages\n";
      return 1;
    }
    ++sent;
    next += period;
    // Sleep in short slices so that a stop signal ends the run within 20 ms.
    while (!stop_requested() && std::chrono::steady_clock::now() < next) {
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
          next - std::chrono::steady_clock::now(), std::chrono::milliseconds(20)));
    }
    // Counters and seq must grow for the car's replay check, whatever the wall clock does.
    m.utime = wall_utime_us();
    counter = p.has("--counter") ? counter + 1 : std::max(counter + 1, m.utime);
    m.seq = p.has("--seq") || !sign ? m.seq + 1 : counter;
  }
  std::cout << "sent " << sent << " " << p.positionals()[0] << " messages\n";
  return 0;
}

const Registration kRegistration("command", "send one operator command (signed with a fleet key)",
                                 run);

}  // namespace
}  // namespace adpilot::cli
