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

// The command line: the command word, the target car, signing, repetition and the LCM link.
ArgParser command_parser() {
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
  return p;
}

// Each command word and the command and mode codes it sends.
std::map<std::string, std::pair<std::int8_t, std::int8_t>> command_codes() {
  using C = adpilot::operator_command_t;
  return {{"engage", {C::COMMAND_ENGAGE, 0}},
          {"disengage", {C::COMMAND_DISENGAGE, 0}},
          {"stop", {C::COMMAND_STOP, 0}},
          {"left", {C::COMMAND_LANE_CHANGE_LEFT, 0}},
          {"right", {C::COMMAND_LANE_CHANGE_RIGHT, 0}},
          {"heartbeat", {C::COMMAND_HEARTBEAT, 0}},
          {"mode=keep", {C::COMMAND_SET_MODE, C::MODE_LANE_KEEP}},
          {"mode=change", {C::COMMAND_SET_MODE, C::MODE_LANE_CHANGE}},
          {"mode=follow", {C::COMMAND_SET_MODE, C::MODE_FOLLOW}},
          {"mode=learn", {C::COMMAND_SET_MODE, C::MODE_LEARN}}};
}

// The message to send and how, from the checked command line.
struct Outgoing {
  std::string word;  // the command word as given, e.g. "heartbeat"
  adpilot::operator_command_t m{};
  bool sign = false;     // --key-file and --sender-id
  double every_s = 0.0;  // 0: send once
  std::int64_t counter = 0;
  bool counter_given = false, seq_given = false;
  std::string channel;
};

// Reads and checks the command word and the options, in the order the errors are reported.
Outgoing read_outgoing(const ArgParser& p) {
  using C = adpilot::operator_command_t;
  if (p.positionals().size() != 1) {
    throw UsageError(
        "give exactly one command: engage, disengage, stop, left, right, heartbeat, mode=...");
  }
  const auto codes = command_codes();
  const auto code = codes.find(p.positionals()[0]);
  if (code == codes.end()) {
    throw UsageError("unknown command '" + p.positionals()[0] +
                     "'; allowed: engage, disengage, stop, left, right, heartbeat, "
                     "mode=keep|change|follow|learn");
  }
  if (!p.has("--target")) {
    throw UsageError("--target ID is required");
  }
  Outgoing out;
  out.word = p.positionals()[0];
  out.sign = p.has("--key-file");
  if (out.sign != p.has("--sender-id")) {
    throw UsageError("--key-file and --sender-id go together");
  }
  if (auto v = p.value("--every")) {
    out.every_s = parse_double("--every", *v);
    if (!(out.every_s >= 0.02 && out.every_s <= 10.0)) {
      throw UsageError("--every: between 0.02 and 10 seconds, not " + *v);
    }
    // A repeated ENGAGE, lane change or mode change would undo an operator's STOP or e-stop
    // within one period: only what keeps the link alive or makes the car safer repeats.
    C probe{};
    probe.command = code->second.first;
    if (!repeatable(probe)) {
      throw UsageError("--every repeats only heartbeat, stop or disengage, not '" + out.word +
                       "' (a repeated " + out.word + " would undo an operator's stop)");
    }
  }
  out.m.utime = wall_utime_us();
  out.m.target_vehicle_id = static_cast<std::int32_t>(parse_long("--target", *p.value("--target")));
  out.m.command = code->second.first;
  out.m.mode = code->second.second;
  out.counter_given = p.has("--counter");
  out.seq_given = p.has("--seq");
  out.counter = out.counter_given ? parse_long("--counter", *p.value("--counter")) : out.m.utime;
  out.m.seq = out.seq_given ? parse_long("--seq", *p.value("--seq")) : (out.sign ? out.counter : 0);
  out.channel = p.value("--channel").value_or("ADPILOT_COMMAND");
  return out;
}

// The fleet key and this station's sender id, for signing.
struct Signer {
  telemetry::FleetKey key{};
  std::int32_t sender = 0;
};

// Loads the signer from --key-file and --sender-id; false (the error printed) when the key file
// cannot be used.
bool load_signer(const ArgParser& p, Signer* signer) {
  try {
    signer->key = telemetry::load_key_file(*p.value("--key-file"));
  } catch (const std::exception& e) {
    std::cerr << "adpilot command: error: " << e.what() << "\n";
    return false;
  }
  signer->sender = static_cast<std::int32_t>(parse_long("--sender-id", *p.value("--sender-id")));
  return true;
}

// Publishes the message once, in an auth_t envelope with the current counter when signing.
bool publish(lcm::LCM& lcm, const Outgoing& out, const Signer& signer) {
  if (out.sign) {
    const auto data =
        telemetry::sign_message(signer.key, out.channel, signer.sender, out.counter, out.m);
    return lcm.publish(out.channel, data.data(), static_cast<unsigned>(data.size())) == 0;
  }
  return lcm.publish(out.channel, &out.m) == 0;
}

// Sends the message every out.every_s seconds until a stop signal, each time with a fresh utime
// and a higher counter and seq.
int publish_every(lcm::LCM& lcm, Outgoing& out, const Signer& signer, const std::string& how) {
  install_stop_signals();
  std::cout << "sending " << out.word << " to " << out.m.target_vehicle_id << " on " << out.channel
            << " every " << out.every_s << " s" << how << " until Ctrl-C" << std::endl;
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(out.every_s));
  auto next = std::chrono::steady_clock::now();
  long sent = 0;
  while (!stop_requested()) {
    if (!publish(lcm, out, signer)) {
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
    out.m.utime = wall_utime_us();
    out.counter = out.counter_given ? out.counter + 1 : std::max(out.counter + 1, out.m.utime);
    out.m.seq = out.seq_given || !out.sign ? out.m.seq + 1 : out.counter;
  }
  std::cout << "sent " << sent << " " << out.word << " messages\n";
  return 0;
}

// adpilot command: sends the command once, or with --every until a stop signal.
int run(const std::vector<std::string>& args) {
  ArgParser p = command_parser();
  if (!p.parse(args)) {
    return 0;
  }
  Outgoing out = read_outgoing(p);

  lcm::LCM lcm(p.value("--url").value_or(telemetry::kDefaultUrl));
  if (!lcm.good()) {
    std::cerr << "adpilot command: error: LCM could not start (for udpm: is there a multicast "
                 "route?)\n";
    return 1;
  }
  Signer signer;
  if (out.sign && !load_signer(p, &signer)) {
    return 1;
  }
  const std::string how = out.sign ? " (signed, counter " + std::to_string(out.counter) + ")"
                                   : std::string(" (unsigned)");
  if (out.every_s != 0.0) {
    return publish_every(lcm, out, signer, how);
  }
  if (!publish(lcm, out, signer)) {
    std::cerr << "adpilot command: error: publish failed\n";
    return 1;
  }
  std::cout << "sent " << out.word << " to " << out.m.target_vehicle_id << " on " << out.channel
            << how << "\n";
  return 0;
}

const Registration kRegistration("command", "send one operator command (signed with a fleet key)",
                                 run);

}  // namespace
}  // namespace adpilot::cli
