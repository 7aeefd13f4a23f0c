// The real binaries on the stop path: adpilotd --sim under SIGHUP,
// SIGQUIT and SIGPIPE (the pattern of the SIGTERM test in test_daemon_sim.cpp), `adpilot pwm
// --neutral --config` with broken configurations (--mock: the register model records the
// writes), the device `adpilot pwm --config` reports, and the PCA9685 lock held by this test
// process against `adpilot pwm` and `adpilotd`.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/hal/linux/device_lock.hpp"
#include "adpilot/hal/linux/pty.hpp"
#include "support/files.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

namespace {

// The car configuration with each `key: value` line (first occurrence, indentation kept) replaced.
std::string car_config(const std::vector<std::pair<std::string, std::string>>& edits) {
  std::istringstream in(adpilot::test::file_text(adpilot::test::config_dir() + "/adpilot.yaml"));
  std::vector<bool> done(edits.size(), false);
  std::string out, l;
  while (std::getline(in, l)) {
    const auto start = l.find_first_not_of(' ');
    for (std::size_t i = 0; i < edits.size(); ++i) {
      const std::string& key = edits[i].first;
      if (!done[i] && start != std::string::npos &&
          l.compare(start, key.size() + 1, key + ":") == 0) {
        l = l.substr(0, start) + key + ": " + edits[i].second;
        done[i] = true;
      }
    }
    out += l + "\n";
  }
  for (const bool d : done) {
    REQUIRE(d);
  }
  return out;
}

// The car's config authenticates commands: the edit that points it at a fleet key of this user,
// mode 0600, in `dir`.
std::pair<std::string, std::string> fleet_key(const adpilot::test::TempDir& dir) {
  const std::string key = dir.write("fleet.key", std::string(64, 'a') + "\n");
  REQUIRE(chmod(key.c_str(), 0600) == 0);
  return {"key_file", key};
}

// The 1-based line of the first `key:` in config/adpilot.yaml (what car_config() edits).
int line_of(const std::string& key) {
  std::istringstream in(adpilot::test::file_text(adpilot::test::config_dir() + "/adpilot.yaml"));
  std::string l;
  for (int n = 1; std::getline(in, l); ++n) {
    const auto start = l.find_first_not_of(' ');
    if (start != std::string::npos && l.compare(start, key.size() + 1, key + ":") == 0) {
      return n;
    }
  }
  FAIL("no " << key << " in config/adpilot.yaml");
  return 0;
}

struct DaemonRun {
  int status = 0;
  std::string out;
  std::string err;
};

// adpilotd --sim in real time; once it says it is running, `signals` are sent in order.
DaemonRun signal_sim_daemon(const std::vector<int>& signals) {
  adpilot::test::TempDir dir;
  const std::string bin = ADPILOTD;
  const std::string err_path = dir.path() + "/stderr.txt";
  int out[2];
  REQUIRE(pipe(out) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    dup2(out[1], STDOUT_FILENO);
    close(out[0]);
    close(out[1]);
    const int e = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(e, STDERR_FILENO);
    const std::string gains = dir.path() + "/gains.txt";
    const std::string config = adpilot::test::config_dir() + "/sim.yaml";
    execl(bin.c_str(), bin.c_str(), "--sim", config.c_str(), "--lcm-url", "memq://", "--gains",
          gains.c_str(), "--realtime-factor", "1", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  std::string first;
  char ch = 0;
  while (read(out[0], &ch, 1) == 1 && ch != '\n') {
    first += ch;
  }
  REQUIRE(first.find("running") != std::string::npos);
  for (const int sig : signals) {
    REQUIRE(kill(pid, sig) == 0);
  }
  DaemonRun r;
  char buf[4096];
  ssize_t n = 0;
  while ((n = read(out[0], buf, sizeof buf)) > 0) {
    r.out.append(buf, static_cast<std::size_t>(n));
  }
  close(out[0]);
  REQUIRE(waitpid(pid, &r.status, 0) == pid);
  r.err = adpilot::test::file_text(err_path);
  return r;
}

void require_clean_neutral_stop(const DaemonRun& r) {
  INFO(r.out);
  INFO(r.err);
  REQUIRE(WIFEXITED(r.status));  // not killed by the signal
  REQUIRE(WEXITSTATUS(r.status) == 0);
  REQUIRE(r.out.find("stop requested (signal)") != std::string::npos);
  // sim.yaml's neutral 1500 us as the chip emits it: 307 counts of 4.88 us (see the SIGTERM test).
  REQUIRE(r.out.find("outputs at exit: steering 1498 us, throttle 1498 us") != std::string::npos);
}

using Output = adpilot::test::CommandOutput;
Output cli(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOT_CLI) + " " + args + " 2>&1");
}
Output daemon(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOTD) + " " + args + " 2>&1");
}

// The mock's JSON record of one LEDn block write for `channel`, the pulse starting at count 0 and
// ending at the datasheet's count (Eq. 1 §7.3.5 prescale; OFF = round(t · 4096 · f' / 1e6) with
// the achieved frame rate f' = osc / (4096 · (prescale + 1)); Table 3 LEDn_ON_L = 0x06 + 4n).
std::string led_write(int channel, double pulse_us, double f_hz = 50.0, double osc_hz = 25e6) {
  const long prescale = std::lround(osc_hz / (4096.0 * f_hz)) - 1;
  const double f_achieved = osc_hz / (4096.0 * static_cast<double>(prescale + 1));
  const long off = std::lround(pulse_us * 4096.0 * f_achieved / 1e6);
  return "{\"register\":" + std::to_string(0x06 + 4 * channel) + ",\"name\":\"LED" +
         std::to_string(channel) + "_ON_L\",\"data\":[0,0," + std::to_string(off & 0xFF) + "," +
         std::to_string((off >> 8) & 0x0F) + "],\"errno\":0}";
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++n;
  }
  return n;
}

}  // namespace

TEST_CASE("adpilotd --sim stops with neutral outputs on SIGHUP and says it does not reload",
          "[stop-path][signals][process]") {
  const DaemonRun r = signal_sim_daemon({SIGHUP});
  require_clean_neutral_stop(r);
  REQUIRE(r.err.find("SIGHUP received: stopping (SIGHUP stops adpilotd, it does not reload") !=
          std::string::npos);
}

TEST_CASE("adpilotd --sim stops with neutral outputs on SIGQUIT", "[stop-path][signals][process]") {
  const DaemonRun r = signal_sim_daemon({SIGQUIT});
  require_clean_neutral_stop(r);
  REQUIRE(r.err.find("SIGQUIT received: stopping") != std::string::npos);
}

TEST_CASE("adpilotd --sim ignores SIGPIPE: it still stops cleanly on the SIGTERM after it",
          "[stop-path][signals][process]") {
  // SIGPIPE (13) is sent first and, being the lower number, is handled first: with the default
  // action the process would die of it before SIGTERM.
  const DaemonRun r = signal_sim_daemon({SIGPIPE, SIGTERM});
  require_clean_neutral_stop(r);
  REQUIRE(r.err.find("SIGTERM received: stopping") != std::string::npos);
}

TEST_CASE("adpilotd --help says what the signals do and the lock's exit status",
          "[stop-path][signals][process]") {
  const Output r = daemon("--help");
  REQUIRE(r.status == 0);
  REQUIRE(r.out.find("SIGHUP stops, it does not reload") != std::string::npos);
  REQUIRE(r.out.find("SIGPIPE is ignored") != std::string::npos);
  REQUIRE(r.out.find("4 the PCA9685 is in use by another process") != std::string::npos);
}

TEST_CASE("adpilot pwm --neutral --config writes neutral despite a bad unrelated key",
          "[stop-path][process]") {
  adpilot::test::TempDir dir;
  const std::string path = dir.write("bad.yaml", car_config({{"mass_kg", "-3.0"},
                                                             {"steering_channel", "2"},
                                                             {"throttle_channel", "5"},
                                                             {"centre_pulse_us", "1520.0"}}));
  const Output r = cli("pwm --mock --neutral --config " + path + " --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  REQUIRE(r.out.find("warning: " + path + ":" + std::to_string(line_of("mass_kg")) +
                     ": vehicle.mass_kg") != std::string::npos);
  REQUIRE(count_of(r.out, led_write(2, 1520.0)) == 1);  // the configured channels and pulses
  REQUIRE(count_of(r.out, led_write(5, 1500.0)) == 1);
  REQUIRE(r.out.find("\"name\":\"LED0_ON_L\"") == std::string::npos);
}

TEST_CASE("adpilot pwm --neutral --config: a bad needed key falls back to its default alone",
          "[stop-path][process]") {
  adpilot::test::TempDir dir;
  const std::string path = dir.write("bad.yaml", car_config({{"steering_channel", "99"},
                                                             {"throttle_channel", "3"},
                                                             {"neutral_pulse_us", "1490.0"}}));
  const Output r = cli("pwm --mock --neutral --config " + path + " --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  REQUIRE(r.out.find(path + ":" + std::to_string(line_of("steering_channel")) +
                     ": devices.steering_channel: '99' is not an integer in [0, 15]; using 0") !=
          std::string::npos);
  REQUIRE(count_of(r.out, led_write(0, 1500.0)) == 1);
  REQUIRE(count_of(r.out, led_write(3, 1490.0)) == 1);
}

TEST_CASE(
    "adpilot pwm --neutral --config: unparsable YAML or a missing file give 1500 us on "
    "channels 0 and 1",
    "[stop-path][process]") {
  adpilot::test::TempDir dir;
  const std::string broken = dir.write("broken.yaml", "devices: {i2c_device: /dev/i2c-3\n");
  for (const std::string& path : {broken, dir.path() + "/missing.yaml"}) {
    const Output r = cli("pwm --mock --neutral --config " + path + " --json");
    INFO(r.out);
    REQUIRE(r.status == 0);
    REQUIRE(r.out.find("warning: " + path) != std::string::npos);
    REQUIRE(r.out.find("\"device\":\"/dev/i2c-8\"") != std::string::npos);
    REQUIRE(r.out.find("\"address\":64") != std::string::npos);
    REQUIRE(count_of(r.out, led_write(0, 1500.0)) == 1);
    REQUIRE(count_of(r.out, led_write(1, 1500.0)) == 1);
  }
}

TEST_CASE("adpilot pwm without --neutral still refuses an invalid configuration",
          "[stop-path][process]") {
  adpilot::test::TempDir dir;
  const std::string path = dir.write("bad.yaml", car_config({{"mass_kg", "-3.0"}}));
  const Output r = cli("pwm --mock --set 0=1500 --config " + path);
  REQUIRE(r.status == 1);
  REQUIRE(r.out.find(path + ":" + std::to_string(line_of("mass_kg")) + ": vehicle.mass_kg") !=
          std::string::npos);
}

TEST_CASE("adpilot pwm --config reports the configuration's I2C device, not /dev/i2c-8",
          "[stop-path][process]") {
  adpilot::test::TempDir dir;
  const std::string path = dir.write(
      "bus3.yaml", car_config({{"i2c_device", "/dev/i2c-3"}, {"pca9685_address", "0x41"}}));
  const Output j = cli("pwm --mock --config " + path + " --set 0=1500 --json");
  INFO(j.out);
  REQUIRE(j.status == 0);
  REQUIRE(j.out.find("\"device\":\"/dev/i2c-3\"") != std::string::npos);
  REQUIRE(j.out.find("\"address\":65") != std::string::npos);
  const Output t = cli("pwm --mock --config " + path + " --set 0=1500");
  INFO(t.out);
  REQUIRE(t.status == 0);
  REQUIRE(t.out.find("register model of /dev/i2c-3 at 0x41") != std::string::npos);
  REQUIRE(t.out.find("/dev/i2c-8") == std::string::npos);
  // --bus without a configuration still names /dev/i2c-<N>.
  const Output b = cli("pwm --mock --bus 5 --set 0=1500");
  REQUIRE(b.out.find("register model of /dev/i2c-5") != std::string::npos);
}

TEST_CASE("adpilot pwm and adpilotd are refused while another process holds the PCA9685",
          "[stop-path][lock][process]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-8", "");  // stands in for the i2c-dev node
  const std::string config =
      dir.write("car.yaml", car_config({{"i2c_device", node}, fleet_key(dir)}));
  const adpilot::hal::linux_::DeviceLock held({node, 0x40, dir.path()});  // this test process
  const std::string in_use =
      "PCA9685 on " + node + " address 0x40 is in use by PID " + std::to_string(getpid());

  const Output set = cli("pwm --config " + config + " --set 0=1500 --lock-dir " + dir.path());
  INFO(set.out);
  REQUIRE(set.status == adpilot::hal::linux_::DeviceBusyError::kExitCode);
  REQUIRE(set.out.find("adpilot pwm: error: " + in_use) != std::string::npos);

  const Output d = daemon("--config " + config + " --lock-dir " + dir.path());
  INFO(d.out);
  REQUIRE(d.status == adpilot::hal::linux_::DeviceBusyError::kExitCode);
  REQUIRE(d.out.find("adpilotd: " + in_use) != std::string::npos);

  // The stop path goes on: it warns and opens the device (which, being a plain file here, then
  // fails as "not an i2c-dev adapter node": so it got past the lock).
  const Output n =
      cli("pwm --neutral --config " + config + " --lock-dir " + dir.path() + " --lock-wait-ms 50");
  INFO(n.out);
  REQUIRE(n.out.find("warning: " + in_use) != std::string::npos);
  REQUIRE(n.out.find("writing neutral anyway") != std::string::npos);
  REQUIRE(n.out.find("not an i2c-dev adapter node") != std::string::npos);
}

TEST_CASE("the stop path takes the lock at once when its holder has just been killed",
          "[stop-path][lock][process]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-8", "");
  const std::string config = dir.write("car.yaml", car_config({{"i2c_device", node}}));
  int ready[2];
  REQUIRE(pipe(ready) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {  // the "daemon": holds the lock until SIGKILL
    close(ready[0]);
    try {
      const adpilot::hal::linux_::DeviceLock lock({node, 0x40, dir.path()});
      (void)!write(ready[1], "L", 1);
      for (;;) {
        pause();
      }
    } catch (...) {
      _exit(1);
    }
  }
  close(ready[1]);
  char ch = 0;
  REQUIRE(read(ready[0], &ch, 1) == 1);
  close(ready[0]);
  REQUIRE(kill(pid, SIGKILL) == 0);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);  // as systemd before ExecStopPost=
  // --lock-wait-ms 0: no waiting at all, the lock must be free now.
  const Output n =
      cli("pwm --neutral --config " + config + " --lock-dir " + dir.path() + " --lock-wait-ms 0");
  INFO(n.out);
  REQUIRE(n.out.find("in use") == std::string::npos);
  REQUIRE(n.out.find("not an i2c-dev adapter node") != std::string::npos);  // past the lock
}

#ifdef ADPILOT_I2C_SHIM
// The real i2c-dev code paths, with tests/support/i2c_shim.cpp preloaded: a plain file is the
// "/dev/i2c-N" node, the shim's register model answers the SMBus ioctls and logs the writes, and
// write(2) bytes (the fatal-signal handler's) land in the file itself.
namespace {

struct ShimBus {
  adpilot::test::TempDir dir;
  std::string node = dir.write("i2c-8", "");
  std::string log = dir.path() + "/smbus.log";
  std::string env() const {
    return "LD_PRELOAD=" + std::string(ADPILOT_I2C_SHIM) + " ADPILOT_I2C_SHIM_NODE=" + node +
           " ADPILOT_I2C_SHIM_LOG=" + log + " ";
  }
};

// The shim's log line for one LEDn block write of `pulses` from channel `first` (datasheet
// counts as in led_write()).
std::string smbus_led_line(int first, const std::vector<double>& pulses) {
  std::string line = "W " + std::to_string(0x06 + 4 * first);
  for (const double us : pulses) {
    const long prescale = std::lround(25e6 / (4096.0 * 50.0)) - 1;
    const double f_achieved = 25e6 / (4096.0 * static_cast<double>(prescale + 1));
    const long off = std::lround(us * 4096.0 * f_achieved / 1e6);
    line += " 0 0 " + std::to_string(off & 0xFF) + " " + std::to_string((off >> 8) & 0x0F);
  }
  return line + "\n";
}

// Waits (bounded, 20 s) until `path` contains `text`; false on timeout.
bool wait_for_text(const std::string& path, const std::string& text) {
  for (int i = 0; i < 2000; ++i) {
    if (adpilot::test::file_text(path).find(text) != std::string::npos) {
      return true;
    }
    timespec t{0, 10 * 1000 * 1000};  // poll period of the bounded wait
    nanosleep(&t, nullptr);
  }
  return false;
}

// The car's adpilotd on the shim bus; returns once its loop has written the neutral LEDn block
// (the fatal-signal handler is armed before the loop starts). No core dump.
pid_t start_car_daemon(const ShimBus& bus, const std::string& config, const std::string& err,
                       bool smbus_only) {
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const rlimit no_core{0, 0};
    setrlimit(RLIMIT_CORE, &no_core);
    const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(e, STDERR_FILENO);
    dup2(e, STDOUT_FILENO);
    setenv("LD_PRELOAD", ADPILOT_I2C_SHIM, 1);
    setenv("ADPILOT_I2C_SHIM_NODE", bus.node.c_str(), 1);
    setenv("ADPILOT_I2C_SHIM_LOG", bus.log.c_str(), 1);
    if (smbus_only) {
      setenv("ADPILOT_I2C_SHIM_SMBUS_ONLY", "1", 1);
    }
    execl(ADPILOTD, ADPILOTD, "--config", config.c_str(), "--lock-dir", bus.dir.path().c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // The loop's first LEDn write (neutral: no fixes) shows it runs.
  const bool running = wait_for_text(bus.log, smbus_led_line(0, {1500.0, 1500.0}));
  INFO(adpilot::test::file_text(err));
  INFO(adpilot::test::file_text(bus.log));
  if (!running) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    FAIL("adpilotd did not start driving the (shim) PCA9685");
  }
  return pid;
}

// config/adpilot.yaml on the shim bus and a pty, LCM in memory, no real-time set-up.
std::string car_daemon_config(const ShimBus& bus, const adpilot::hal::linux_::PseudoTerminal& gps) {
  return bus.dir.write("car.yaml", car_config({{"serial_device", gps.slave_path()},
                                               fleet_key(bus.dir),
                                               {"i2c_device", bus.node},
                                               {"url", "\"memq://\""},
                                               {"lock_memory", "false"},
                                               {"fifo_priority", "0"},
                                               {"cpu_affinity", "[]"},
                                               {"gains_path", bus.dir.path() + "/gains.txt"}}));
}

}  // namespace

TEST_CASE(
    "ExecStopPost's adpilot pwm --neutral writes neutral on the real i2c-dev path despite "
    "a broken configuration, and names the configured device",
    "[stop-path][process][i2c-shim]") {
  ShimBus bus;
  const std::string config =
      bus.dir.write("car.yaml", car_config({{"i2c_device", bus.node}, {"mass_kg", "-3.0"}}));
  const Output r = adpilot::test::run_command(bus.env() + ADPILOT_CLI + " pwm --neutral --config " +
                                              config + " --lock-dir " + bus.dir.path() + " 2>&1");
  INFO(r.out);
  REQUIRE(r.status == 0);
  REQUIRE(r.out.find("vehicle.mass_kg") != std::string::npos);                      // the warning
  REQUIRE(r.out.find("PCA9685 on " + bus.node + " at 0x40") != std::string::npos);  // item 11
  const std::string log = adpilot::test::file_text(bus.log);
  INFO(log);
  REQUIRE(log.find(smbus_led_line(0, {1500.0})) != std::string::npos);
  REQUIRE(log.find(smbus_led_line(1, {1500.0})) != std::string::npos);
  REQUIRE(log.find("E ") == std::string::npos);
}

TEST_CASE(
    "the real adpilotd refuses a second daemon and adpilot pwm, writes neutral on SIGABRT and "
    "dies of it, and then the stop path gets the lock at once",
    "[stop-path][process][i2c-shim][fatal][lock]") {
  ShimBus bus;
  adpilot::hal::linux_::PseudoTerminal gps;  // the Marvelmind port (silent: no fixes)
  const std::string config = car_daemon_config(bus, gps);
  const pid_t pid = start_car_daemon(bus, config, bus.dir.path() + "/adpilotd.err", false);
  REQUIRE(adpilot::test::file_text(bus.node).empty());  // nothing but ioctls so far
  const std::string in_use =
      "PCA9685 on " + bus.node + " address 0x40 is in use by PID " + std::to_string(pid);

  // Two real processes on one PCA9685: a second daemon (another serial port) and the bench tool.
  const std::string other =
      bus.dir.write("other.yaml", car_config({{"serial_device", bus.dir.path() + "/ttyACM9"},
                                              {"i2c_device", bus.node},
                                              fleet_key(bus.dir),
                                              {"gains_path", bus.dir.path() + "/gains2.txt"}}));
  const Output second = adpilot::test::run_command(bus.env() + ADPILOTD + " --config " + other +
                                                   " --lock-dir " + bus.dir.path() + " 2>&1");
  CHECK(second.status == adpilot::hal::linux_::DeviceBusyError::kExitCode);
  CHECK(second.out.find("adpilotd: " + in_use) != std::string::npos);
  const Output set =
      adpilot::test::run_command(bus.env() + ADPILOT_CLI + " pwm --config " + config +
                                 " --set 1=1700 --lock-dir " + bus.dir.path() + " 2>&1");
  CHECK(set.status == adpilot::hal::linux_::DeviceBusyError::kExitCode);
  CHECK(set.out.find(in_use) != std::string::npos);
  CHECK(adpilot::test::file_text(bus.log).find(smbus_led_line(1, {1700.0})) == std::string::npos);

  // The watchdog's kill: SIGABRT. The handler writes both channels' LEDn registers with write(2).
  REQUIRE(kill(pid, SIGABRT) == 0);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGABRT);
  const std::string raw = adpilot::test::file_text(bus.node);
  std::string expected;
  for (int ch = 0; ch < 2; ++ch) {
    const std::vector<std::uint8_t> m = [&] {
      const long prescale = std::lround(25e6 / (4096.0 * 50.0)) - 1;
      const double f_achieved = 25e6 / (4096.0 * static_cast<double>(prescale + 1));
      const long off = std::lround(1500.0 * 4096.0 * f_achieved / 1e6);
      return std::vector<std::uint8_t>{static_cast<std::uint8_t>(0x06 + 4 * ch), 0, 0,
                                       static_cast<std::uint8_t>(off & 0xFF),
                                       static_cast<std::uint8_t>((off >> 8) & 0x0F)};
    }();
    expected.append(m.begin(), m.end());
  }
  REQUIRE(raw == expected);

  // ExecStopPost= right after: the dead daemon's locks are gone, no waiting needed.
  const std::size_t before = adpilot::test::file_text(bus.log).size();
  const Output stop =
      adpilot::test::run_command(bus.env() + ADPILOT_CLI + " pwm --neutral --config " + config +
                                 " --lock-dir " + bus.dir.path() + " --lock-wait-ms 0 2>&1");
  INFO(stop.out);
  REQUIRE(stop.status == 0);
  REQUIRE(stop.out.find("in use") == std::string::npos);
  const std::string written = adpilot::test::file_text(bus.log).substr(before);
  INFO(written);
  REQUIRE(written.find(smbus_led_line(0, {1500.0})) != std::string::npos);
  REQUIRE(written.find(smbus_led_line(1, {1500.0})) != std::string::npos);
}

TEST_CASE("on an SMBus-only adapter the fatal-signal neutral goes out as I2C-block ioctls",
          "[stop-path][process][i2c-shim][fatal]") {
  ShimBus bus;
  adpilot::hal::linux_::PseudoTerminal gps;
  const std::string config = car_daemon_config(bus, gps);
  const pid_t pid = start_car_daemon(bus, config, bus.dir.path() + "/adpilotd.err", true);
  const std::size_t before = adpilot::test::file_text(bus.log).size();
  REQUIRE(kill(pid, SIGABRT) == 0);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGABRT);
  REQUIRE(adpilot::test::file_text(bus.node)
              .empty());  // no write(2): the adapter cannot do plain I2C messages
  // The last two SMBus writes are the handler's, one channel each (the loop writes both at once).
  const std::string log = adpilot::test::file_text(bus.log);
  const std::string tail = smbus_led_line(0, {1500.0}) + smbus_led_line(1, {1500.0});
  INFO(log.substr(before));
  REQUIRE(log.size() >= tail.size());
  REQUIRE(log.compare(log.size() - tail.size(), tail.size(), tail) == 0);
}
#endif
