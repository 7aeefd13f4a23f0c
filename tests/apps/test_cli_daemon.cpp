// adpilotd's command line and `adpilot pwm --config` (the service's ExecStopPost) end to end:
// they run the real binaries.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <lcm/lcm-cpp.hpp>
#include <sstream>
#include <string>

#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/telemetry/inbound.hpp"
#include "support/files.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using Catch::Matchers::Contains;

namespace {

using Output = adpilot::test::CommandOutput;

Output run(const std::string& binary, const std::string& args) {
  return adpilot::test::run_command(binary + " " + args + " 2>&1");
}

Output adpilotd(const std::string& args) {
  return run(ADPILOTD, args);
}
Output adpilot_cli(const std::string& args) {
  return run(ADPILOT_CLI, args);
}

// The car's side of a signed link on a udpm port of the test's own (loopback multicast route,
// ttl=0): a fleet key in `dir` (mode 0600) and `sender` as the only allowed station.
adpilot::telemetry::TelemetryConfig signed_link(const adpilot::test::TempDir& dir, int port_base,
                                                std::int32_t sender) {
  adpilot::telemetry::TelemetryConfig c;
  c.url = "udpm://239.255.76.67:" + std::to_string(port_base + ::getpid() % 20000) + "?ttl=0";
  c.auth.enabled = true;
  c.auth.key_file = dir.write("fleet.key", std::string(64, 'b') + "\n");
  REQUIRE(::chmod(c.auth.key_file.c_str(), 0600) == 0);
  c.auth.sender_ids = {sender};
  return c;
}

}  // namespace

TEST_CASE("adpilotd --check-config accepts the shipped configurations") {
  for (const char* name : {"adpilot.yaml", "sim.yaml"}) {
    const auto r = adpilotd("--check-config " + adpilot::test::config_dir() + "/" + name);
    INFO(r.out);
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Contains(std::string(name) + ": OK"));
    CHECK_THAT(r.out, Contains("K0"));
  }
}

TEST_CASE("adpilotd --check-config names the file, line and key of an error, exit 1") {
  adpilot::test::TempDir dir;
  std::string text = adpilot::test::file_text(adpilot::test::config_dir() + "/adpilot.yaml");
  const std::string from = "fifo_priority: 80";
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), "fifo_priority: 120");
  const int line =
      1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  const std::string path = dir.write("bad.yaml", text);
  const auto r = adpilotd("--check-config " + path);
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains(path + ":" + std::to_string(line) + ":"));
  CHECK_THAT(r.out, Contains("runtime.fifo_priority"));
  CHECK_THAT(r.out, Contains("[0, 99]"));
}

TEST_CASE("adpilotd --version prints the project's version and starts nothing") {
  const auto r = adpilotd("--version");
  CHECK(r.status == 0);
  CHECK(r.out == "adpilotd " ADPILOT_EXPECTED_VERSION "\n");
}

TEST_CASE("adpilotd rejects bad command lines with exit 2 and explains --help") {
  CHECK(adpilotd("--help").status == 0);
  CHECK_THAT(adpilotd("--help").out, Contains("--check-config"));
  const auto unknown = adpilotd("--frobnicate");
  CHECK(unknown.status == 2);
  CHECK_THAT(unknown.out, Contains("--frobnicate"));
  // Simulator-only options need --sim; a car configuration cannot be simulated.
  const auto no_sim = adpilotd("--config " + adpilot::test::config_dir() + "/sim.yaml --ticks 5");
  CHECK(no_sim.status == 2);
  CHECK_THAT(no_sim.out, Contains("need --sim"));
  const auto car = adpilotd("--sim " + adpilot::test::config_dir() + "/adpilot.yaml");
  CHECK(car.status == 2);
  CHECK_THAT(car.out, Contains("no `sim:` section"));
  const auto ticks = adpilotd("--sim " + adpilot::test::config_dir() + "/sim.yaml --ticks 0");
  CHECK(ticks.status == 2);
  const auto state =
      adpilotd("--sim " + adpilot::test::config_dir() + "/sim.yaml --learning-state oracle");
  CHECK(state.status == 2);
  CHECK_THAT(state.out, Contains("estimate or truth"));
  const auto feedback =
      adpilotd("--sim " + adpilot::test::config_dir() + "/sim.yaml --feedback velocity");
  CHECK(feedback.status == 2);
  CHECK_THAT(feedback.out, Contains("state or output"));
}

TEST_CASE("adpilotd --sim --feedback output drives from outputs and keeps its own gain file") {
  adpilot::test::TempDir dir;
  const std::string gains = dir.path() + "/out-gains.txt";
  const auto r =
      adpilotd("--sim " + adpilot::test::config_dir() + "/sim.yaml --feedback output --quiet " +
               "--lcm-url memq:// --ticks 200 --gains " + gains);
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("OUTPUT FEEDBACK"));
  CHECK_THAT(r.out, Contains("bin 0 at 0.2903 m/s: learned"));
  // --gains names the output-feedback file in this mode: 6 gains per learned bin.
  const std::string text = adpilot::test::file_text(gains);
  CHECK_THAT(text, Contains("gain_size=6"));
}

// The shipped car configuration with telemetry.auth.key_file pointing at a test key of `mode`
// (created here, never a committed secret).
std::string car_config_with_key(adpilot::test::TempDir& dir, mode_t mode) {
  std::string text = adpilot::test::file_text(adpilot::test::config_dir() + "/adpilot.yaml");
  const std::string from = "key_file: /etc/adpilot/fleet.key";
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  const std::string key = dir.write("fleet.key", std::string(64, 'a') + "\n");
  REQUIRE(::chmod(key.c_str(), mode) == 0);
  text.replace(at, from.size(), "key_file: " + key);
  return dir.write("car.yaml", text);
}

TEST_CASE("adpilotd on the car refuses to start with a fleet key others can read") {
  adpilot::test::TempDir dir;
  const auto r = adpilotd("--config " + car_config_with_key(dir, 0644));
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("telemetry.auth.key_file"));
  CHECK_THAT(r.out, Contains("mode 0644"));
}

TEST_CASE("adpilotd on the car without its devices fails at set-up, before any output") {
  adpilot::test::TempDir dir;
  const std::string path = car_config_with_key(dir, 0600);
  // The shipped devices do not exist on a CI machine: a one-line reason, exit 1.
  const auto r = adpilotd("--config " + path);
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("/dev/"));
}

TEST_CASE("adpilot pwm --neutral --config sets the car's calibrated neutral on its channels") {
  const std::string config = adpilot::test::config_dir() + "/adpilot.yaml";
  const adpilot::runtime::DaemonConfig c = adpilot::runtime::load_daemon_config(config);
  const auto r = adpilot_cli("pwm --mock --config " + config + " --neutral --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  // Datasheet §7.3.5 with the configured frame rate and oscillator, then µs → counts.
  namespace p = adpilot::drivers::pca9685;
  const std::uint8_t prescale = p::prescale_for(c.pwm.chip.frequency_hz, c.pwm.chip.oscillator_hz);
  CHECK_THAT(r.out, Contains("\"prescale\":" + std::to_string(prescale)));
  const auto counts = [&](double us) {
    return static_cast<int>(
        std::lround(us / p::count_duration_us(prescale, c.pwm.chip.oscillator_hz)));
  };
  CHECK_THAT(r.out, Contains("\"channel\":" + std::to_string(c.devices.steering_channel)));
  CHECK_THAT(r.out, Contains("\"off\":" +
                             std::to_string(counts(c.pwm.actuation.steering.centre_pulse_us))));
  CHECK_THAT(r.out, Contains("\"channel\":" + std::to_string(c.devices.throttle_channel)));
  CHECK_THAT(r.out,
             Contains("\"off\":" + std::to_string(counts(c.pwm.actuation.esc.neutral_pulse_us))));
  const auto clash = adpilot_cli("pwm --mock --config " + config + " --neutral --bus 1");
  CHECK(clash.status == 2);
  CHECK_THAT(clash.out, Contains("--config already gives what --bus sets"));
}

TEST_CASE("adpilot command signs commands that the car's inbound side accepts", "[udpm]") {
  // Two processes on a udpm port of this test's own (loopback multicast route, ttl=0).
  adpilot::test::TempDir dir;
  const adpilot::telemetry::TelemetryConfig c = signed_link(dir, 21000, 200);
  const std::string& key = c.auth.key_file;
  lcm::LCM lcm(c.url);
  REQUIRE(lcm.good());
  adpilot::telemetry::Inbound in(c);
  in.subscribe(lcm);  // the receive socket exists before anything is sent
  const std::string send = "command --target 1 --url '" + c.url + "' ";
  const auto signed_engage = adpilot_cli(send + "engage --key-file " + key + " --sender-id 200");
  INFO(signed_engage.out);
  REQUIRE(signed_engage.status == 0);
  CHECK_THAT(signed_engage.out, Contains("signed"));
  const auto unsigned_engage = adpilot_cli(send + "engage");
  REQUIRE(unsigned_engage.status == 0);
  const auto world_key = dir.write("open.key", std::string(64, 'b'));
  REQUIRE(::chmod(world_key.c_str(), 0644) == 0);
  const auto refused = adpilot_cli(send + "left --key-file " + world_key + " --sender-id 200");
  CHECK(refused.status == 1);
  CHECK_THAT(refused.out, Contains("mode 0644"));
  // Both datagrams are in the socket already; handle until both are dispatched (bounded).
  using adpilot::telemetry::Input;
  for (int i = 0;
       i < 20 &&
       in.stats(Input::kCommand).received + in.stats(Input::kCommand).rejected_total() < 2;
       ++i) {
    lcm.handleTimeout(500);
  }
  adpilot::operator_command_t out[4];
  const auto now = std::chrono::duration_cast<std::chrono::microseconds>(
                       std::chrono::system_clock::now().time_since_epoch())
                       .count();
  REQUIRE(in.drain(now, out, 4) == 1);
  CHECK(out[0].command == adpilot::operator_command_t::COMMAND_ENGAGE);
  CHECK(in.stats(Input::kCommand)
            .rejected[static_cast<std::size_t>(adpilot::telemetry::Reject::kUnauthenticated)] == 1);
  in.unsubscribe(lcm);
}

TEST_CASE("adpilot command heartbeat --every sends signed heartbeats the car accepts until SIGTERM",
          "[udpm]") {
  adpilot::test::TempDir dir;
  const adpilot::telemetry::TelemetryConfig c = signed_link(dir, 41000, 201);
  const std::string& key = c.auth.key_file;
  lcm::LCM lcm(c.url);
  REQUIRE(lcm.good());
  adpilot::telemetry::Inbound in(c);
  in.subscribe(lcm);
  const std::string log = dir.path() + "/heartbeat.log";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string cmd = std::string(ADPILOT_CLI) +
                            " command heartbeat --every 0.05 --target 1 --url '" + c.url +
                            "' --key-file " + key + " --sender-id 201 >" + log + " 2>&1";
    ::execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Every accepted heartbeat passed the replay check: its counter was higher than the last.
  using adpilot::telemetry::Input;
  adpilot::operator_command_t out[8];
  std::size_t accepted = 0;
  for (int i = 0; i < 100 && accepted < 4; ++i) {
    lcm.handleTimeout(200);
    const auto now = std::chrono::duration_cast<std::chrono::microseconds>(
                         std::chrono::system_clock::now().time_since_epoch())
                         .count();
    const std::size_t n = in.drain(now, out, 8);
    for (std::size_t j = 0; j < n; ++j) {
      CHECK(out[j].command == adpilot::operator_command_t::COMMAND_HEARTBEAT);
    }
    accepted += n;
  }
  REQUIRE(::kill(pid, SIGTERM) == 0);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  const std::string printed = adpilot::test::file_text(log);
  INFO(printed);
  CHECK(accepted >= 4);
  CHECK(in.stats(Input::kCommand).rejected_total() == 0);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK_THAT(printed, Contains("every 0.05 s (signed") && Contains("heartbeat messages"));
  in.unsubscribe(lcm);
}

TEST_CASE("adpilot command --every refuses a period outside [0.02, 10] s") {
  const auto r = adpilot_cli("command heartbeat --target 1 --every 0.001");
  CHECK(r.status == 2);
  CHECK_THAT(r.out, Contains("--every"));
}

TEST_CASE("adpilot command --every never repeats an ENGAGE, a lane change or a mode change") {
  // Repeated, they would re-engage the car within one period after an operator's STOP.
  for (const char* c : {"engage", "left", "right", "mode=follow"}) {
    const auto r = adpilot_cli(std::string("command ") + c + " --target 1 --every 0.2");
    INFO(c << ": " << r.out);
    CHECK(r.status == 2);
    CHECK_THAT(r.out, Contains("repeats only heartbeat, stop or disengage"));
  }
}
