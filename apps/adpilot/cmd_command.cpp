// adpilot command: sends one operator_command_t on ADPILOT_COMMAND, signed in an auth_t envelope
// (docs/authentication.md) when a fleet key is given.

#include <chrono>
#include <iostream>
#include <lcm/lcm-cpp.hpp>
#include <map>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/telemetry/auth.hpp"
#include "adpilot/telemetry/messages.hpp"

namespace adpilot::cli {
namespace {

std::int64_t wall_utime_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int run(const std::vector<std::string>& args) {
  using C = adpilot::operator_command_t;
  ArgParser p("adpilot command",
              "engage|disengage|stop|left|right|mode=keep|change|follow|learn --target ID "
              "[--key-file FILE --sender-id ID [--counter N]] [--url URL] [--channel NAME]",
              "Sends one operator command to the car with id --target. With --key-file the\n"
              "command is signed (HMAC-SHA256, an auth_t envelope) as --sender-id, with the\n"
              "counter --counter or, by default, the wall clock in microseconds (each sender's\n"
              "counters must increase). adpilotd with telemetry.auth enabled refuses an unsigned\n"
              "ENGAGE, lane change or mode change; STOP and DISENGAGE pass unsigned unless\n"
              "telemetry.auth.accept_unauthenticated_stop is false.");
  p.add_option("--target", "ID", "target_vehicle_id (telemetry.limits.own_vehicle_id of the car)");
  p.add_option("--key-file", "FILE", "fleet key: 64 hex digits or 32 bytes, mode 0600 or 0400");
  p.add_option("--sender-id", "ID", "this station's id, one of telemetry.auth.sender_ids");
  p.add_option("--counter", "N", "envelope counter (default: wall clock, microseconds)");
  p.add_option("--seq", "N", "operator_command_t.seq (default: the counter or 0)");
  p.add_option("--url", "URL", "LCM URL (default udpm://239.255.76.67:7667?ttl=0)");
  p.add_option("--channel", "NAME", "channel (default ADPILOT_COMMAND)");
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1) {
    throw UsageError("give exactly one command: engage, disengage, stop, left, right, mode=...");
  }
  const std::map<std::string, std::pair<std::int8_t, std::int8_t>> codes = {
      {"engage", {C::COMMAND_ENGAGE, 0}},
      {"disengage", {C::COMMAND_DISENGAGE, 0}},
      {"stop", {C::COMMAND_STOP, 0}},
      {"left", {C::COMMAND_LANE_CHANGE_LEFT, 0}},
      {"right", {C::COMMAND_LANE_CHANGE_RIGHT, 0}},
      {"mode=keep", {C::COMMAND_SET_MODE, C::MODE_LANE_KEEP}},
      {"mode=change", {C::COMMAND_SET_MODE, C::MODE_LANE_CHANGE}},
      {"mode=follow", {C::COMMAND_SET_MODE, C::MODE_FOLLOW}},
      {"mode=learn", {C::COMMAND_SET_MODE, C::MODE_LEARN}}};
  const auto code = codes.find(p.positionals()[0]);
  if (code == codes.end()) {
    throw UsageError("unknown command '" + p.positionals()[0] +
                     "'; allowed: engage, disengage, stop, left, right, mode=keep|change|"
                     "follow|learn");
  }
  if (!p.has("--target")) {
    throw UsageError("--target ID is required");
  }
  const bool sign = p.has("--key-file");
  if (sign != p.has("--sender-id")) {
    throw UsageError("--key-file and --sender-id go together");
  }
  C m{};
  m.utime = wall_utime_us();
  m.target_vehicle_id = static_cast<std::int32_t>(parse_long("--target", *p.value("--target")));
  m.command = code->second.first;
  m.mode = code->second.second;
  const std::int64_t counter =
      p.has("--counter") ? parse_long("--counter", *p.value("--counter")) : m.utime;
  m.seq = p.has("--seq") ? parse_long("--seq", *p.value("--seq")) : (sign ? counter : 0);
  const std::string channel = p.value("--channel").value_or("ADPILOT_COMMAND");

  lcm::LCM lcm(p.value("--url").value_or(telemetry::kDefaultUrl));
  if (!lcm.good()) {
    std::cerr << "adpilot command: error: LCM could not start (for udpm: is there a multicast "
                 "route?)\n";
    return 1;
  }
  int rc = 0;
  if (sign) {
    telemetry::FleetKey key{};
    try {
      key = telemetry::load_key_file(*p.value("--key-file"));
    } catch (const std::exception& e) {
      std::cerr << "adpilot command: error: " << e.what() << "\n";
      return 1;
    }
    const auto sender =
        static_cast<std::int32_t>(parse_long("--sender-id", *p.value("--sender-id")));
    const auto data = telemetry::sign_message(key, channel, sender, counter, m);
    rc = lcm.publish(channel, data.data(), static_cast<unsigned>(data.size()));
  } else {
    rc = lcm.publish(channel, &m);
  }
  if (rc != 0) {
    std::cerr << "adpilot command: error: publish failed\n";
    return 1;
  }
  std::cout << "sent " << p.positionals()[0] << " to " << m.target_vehicle_id << " on " << channel
            << (sign ? " (signed, counter " + std::to_string(counter) + ")" : " (unsigned)")
            << "\n";
  return 0;
}

const Registration kRegistration("command", "send one operator command (signed with a fleet key)",
                                 run);

}  // namespace
}  // namespace adpilot::cli
