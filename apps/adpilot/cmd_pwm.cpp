// adpilot pwm: bench tool for the PCA9685 PWM board (steering servo, ESC) — bring it up, set
// pulses, sweep a channel, neutral, all off; --mock runs against the register-file model and
// prints the register writes and the resulting pulses instead of touching hardware.
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/hal/linux/device_lock.hpp"
#include "adpilot/hal/linux/linux_i2c_bus.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/stop_path_config.hpp"
#include "pwm_report.hpp"

namespace adpilot::cli {
namespace {

using pwm::ChannelSet;
using pwm::check;
using pwm::PwmRun;
using pwm::Sweep;

constexpr double kBenchMinPulseUs = 500.0;  // wider than any servo / ESC: a typo guard
constexpr double kBenchMaxPulseUs = 2500.0;

int parse_channel(const std::string& what, const std::string& text) {
  const long ch = parse_long(what, text);
  if (ch < 0 || ch >= drivers::Pca9685::kChannels) {
    throw UsageError(what + ": channel " + text + " is not 0..15");
  }
  return static_cast<int>(ch);
}

double parse_pulse(const std::string& what, const std::string& text) {
  const double us = parse_double(what, text);
  if (us < kBenchMinPulseUs || us > kBenchMaxPulseUs) {
    throw UsageError(what + ": " + text + " µs is outside the bench range 500..2500 µs");
  }
  return us;
}

ChannelSet parse_set(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos) {
    throw UsageError("--set needs CH=US, e.g. --set 0=1500, got '" + text + "'");
  }
  return {parse_channel("--set", text.substr(0, eq)), parse_pulse("--set", text.substr(eq + 1))};
}

// The PCA9685 lock, the same one adpilotd holds. --set, --sweep and --off are
// refused while another process holds it (DeviceBusyError). --neutral is the stop path
// (ExecStopPost=): it waits up to --lock-wait-ms for the lock, which a daemon that has just died
// has already released (flock goes with the process), and then writes neutral even if another
// process still holds it, with a warning naming that PID: neutral only makes the car safer.
std::unique_ptr<hal::linux_::DeviceLock> take_lock(const ArgParser& p, const std::string& device,
                                                   std::uint8_t address) {
  const hal::linux_::DeviceLockConfig c{
      device, address, p.value("--lock-dir").value_or(hal::linux_::default_lock_dir())};
  const bool neutral = p.has("--neutral");
  const long wait_ms = parse_long("--lock-wait-ms", p.value("--lock-wait-ms").value_or("1000"));
  if (wait_ms < 0 || wait_ms > 60000) {
    throw UsageError("--lock-wait-ms: 0..60000");
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  for (;;) {
    try {
      auto lock = std::make_unique<hal::linux_::DeviceLock>(c);
      if (!lock->warning().empty()) {
        std::cerr << "adpilot pwm: warning: " << lock->warning() << "\n";
      }
      return lock;
    } catch (const hal::linux_::DeviceBusyError& e) {
      if (!neutral) {
        throw;
      }
      if (std::chrono::steady_clock::now() >= deadline) {
        std::cerr << "adpilot pwm: warning: " << e.what()
                  << (e.holder() > 0 && !hal::linux_::process_exists(e.holder())
                          ? " (that PID no longer exists)"
                          : "")
                  << "; writing neutral anyway (--neutral only makes the car safer)\n";
        return nullptr;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));  // bounded poll on the lock
    }
  }
}

ArgParser pwm_parser() {
  ArgParser p(
      "adpilot pwm",
      "[--mock] [--config FILE] [--bus N] [--addr A] [--freq HZ] [--osc HZ] [--set CH=US ...] "
      "[--sweep CH] [--neutral] [--off] [--json]",
      "Bench tool for the PCA9685 PWM board. Brings the chip up (all outputs off, MODE2\n"
      "OUTDRV, sleep, prescale, wake, 500 us, restart, read-back), then sets pulses.\n"
      "The chip keeps emitting the last pulses after the tool exits; --off stops them\n"
      "(ALL_LED_OFF_H full-off, no bring-up, no sleep). On the AGX Xavier the header\n"
      "pins 3/5 are /dev/i2c-8 (bus 1 has the on-module power monitors at 0x40/0x41).\n\n"
      "--neutral --config FILE is the stop path (ExecStopPost= of adpilotd.service): it\n"
      "reads only devices.i2c_device, pca9685_address, steering_channel, throttle_channel,\n"
      "pwm.chip.frequency_hz, oscillator_hz, pwm.steering.centre_pulse_us and\n"
      "pwm.esc.neutral_pulse_us; any other error in FILE, a bad one of these, an unreadable\n"
      "or invalid file is a warning, and the value falls back to its default (/dev/i2c-8,\n"
      "0x40, channels 0 and 1, 50 Hz, 25 MHz, 1500 us).\n"
      "The PCA9685 is locked like adpilotd does (flock on the i2c-dev node and the lock\n"
      "file pca9685-i2c-N-0xNN.lock in --lock-dir holding the PID): --set, --sweep and\n"
      "--off exit with status 4 while another process holds it; --neutral waits\n"
      "--lock-wait-ms for it and then writes neutral anyway, with a warning.");
  p.add_flag("--mock", "use the MockPca9685 register model: print register writes and pulses");
  p.add_option("--config", "FILE",
               "take the I2C device, address, frame rate, oscillator, channels and neutral "
               "pulses from adpilotd's configuration (ExecStopPost of adpilotd.service); "
               "the whole file must be valid except with --neutral");
  p.add_option("--bus", "N", "I2C bus number, /dev/i2c-N (default 8)");
  p.add_option("--addr", "A", "7-bit address, decimal or 0x.. (default 0x40)");
  p.add_option("--freq", "HZ", "frame rate (default 50)");
  p.add_option("--osc", "HZ", "calibrated oscillator frequency (default 25000000)");
  p.add_option("--mock-osc", "HZ", "the mock chip's true oscillator (default: --osc)");
  p.add_repeatable_option("--set", "CH=US",
                          "set channel CH to a pulse of US microseconds (repeatable)");
  p.add_option("--sweep", "CH", "sweep channel CH from --sweep-from to --sweep-to and back");
  p.add_option("--sweep-from", "US", "sweep start (default 1000)");
  p.add_option("--sweep-to", "US", "sweep end (default 2000)");
  p.add_option("--sweep-step", "US", "sweep step (default 10)");
  p.add_option("--sweep-dwell-ms", "MS", "time per sweep step (default 40)");
  p.add_flag("--neutral", "set the --channels to --neutral-us (servo centre / ESC neutral)");
  p.add_option("--channels", "LIST", "channels for --neutral, e.g. 0,1 (default 0,1)");
  p.add_option("--neutral-us", "US", "neutral pulse (default 1500)");
  p.add_flag("--off", "all outputs off (full-off) and exit");
  p.add_option(
      "--lock-dir", "DIR",
      "directory of the PCA9685 lock file (default $RUNTIME_DIRECTORY, else /run/adpilot)");
  p.add_option("--lock-wait-ms", "MS",
               "--neutral: how long to wait for the lock before writing anyway (default 1000)");
  p.add_flag("--json", "print one JSON object");
  return p;
}

// --config: the daemon's devices, chip and neutral pulses. The stop path (--neutral, the unit's
// ExecStopPost=) reads only those keys and tolerates everything else; the other modes need the
// whole file to be valid, as adpilotd does.
std::optional<runtime::StopPathConfig> read_daemon_config(const ArgParser& p) {
  const auto v = p.value("--config");
  if (!v) {
    return std::nullopt;
  }
  for (const char* o : {"--bus", "--addr", "--freq", "--osc", "--channels", "--neutral-us"}) {
    if (p.has(o)) {
      throw UsageError(std::string("--config already gives what ") + o + " sets");
    }
  }
  std::optional<runtime::StopPathConfig> daemon;
  if (p.has("--neutral")) {
    std::vector<std::string> warnings;
    daemon = runtime::load_stop_path_config(*v, warnings);
    for (const std::string& w : warnings) {
      std::cerr << "adpilot pwm: warning: " << w << "\n";
    }
  } else {
    std::vector<std::string> unused;
    const runtime::DaemonConfig strict = runtime::load_daemon_config(*v);  // throws
    daemon = runtime::load_stop_path_config(*v, unused);
    daemon->chip = strict.pwm.chip;  // all of it (oscillator_wait_us, ...), not just two keys
  }
  return daemon;
}

// The bus and address: the configuration's, then --bus and --addr.
hal::linux_::LinuxI2cBusConfig read_bus(const ArgParser& p,
                                        const std::optional<runtime::StopPathConfig>& daemon) {
  hal::linux_::LinuxI2cBusConfig bus_config;
  if (daemon) {
    bus_config.device_path = daemon->i2c_device;
    bus_config.address = daemon->pca9685_address;
  }
  if (auto v = p.value("--bus")) {
    const long bus = parse_long("--bus", *v);
    if (bus < 0 || bus > 255) {
      throw UsageError("--bus: " + *v + " is not a bus number");
    }
    bus_config.bus = static_cast<int>(bus);
  }
  if (auto v = p.value("--addr")) {
    char* end = nullptr;
    const long a = std::strtol(v->c_str(), &end, 0);
    if (v->empty() || *end != '\0' || a < 0x03 || a > 0x77) {
      throw UsageError("--addr: '" + *v + "' is not a 7-bit device address 0x03..0x77");
    }
    bus_config.address = static_cast<std::uint8_t>(a);
  }
  return bus_config;
}

// The chip: the configuration's, then --freq and --osc; validated.
drivers::Pca9685Config read_chip(const ArgParser& p,
                                 const std::optional<runtime::StopPathConfig>& daemon) {
  drivers::Pca9685Config config;
  if (daemon) {
    config = daemon->chip;
  }
  if (auto v = p.value("--freq")) {
    config.frequency_hz = parse_double("--freq", *v);
  }
  if (auto v = p.value("--osc")) {
    config.oscillator_hz = parse_double("--osc", *v);
  }
  try {
    config.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return config;
}

// The pulses to set, in order: neutral (the car's own, or --neutral-us on --channels), then --set.
std::vector<ChannelSet> read_plan(const ArgParser& p,
                                  const std::optional<runtime::StopPathConfig>& daemon,
                                  const std::vector<ChannelSet>& sets) {
  std::vector<ChannelSet> plan;
  if (p.has("--neutral") && daemon) {
    // The car's own neutral: servo centre (trim) and ESC neutral from the calibration.
    plan.push_back({daemon->steering_channel, daemon->steering_neutral_us});
    if (daemon->throttle_channel != daemon->steering_channel) {
      plan.push_back({daemon->throttle_channel, daemon->throttle_neutral_us});
    }
  } else if (p.has("--neutral")) {
    const double neutral_us = parse_pulse("--neutral-us", p.value("--neutral-us").value_or("1500"));
    const std::string list = p.value("--channels").value_or("0,1");
    for (const double ch : parse_double_list("--channels", list)) {
      plan.push_back(
          {parse_channel("--channels", std::to_string(static_cast<long>(ch))), neutral_us});
    }
  }
  plan.insert(plan.end(), sets.begin(), sets.end());
  return plan;
}

Sweep read_sweep(const ArgParser& p) {
  Sweep s;
  if (auto v = p.value("--sweep")) {
    s.channel = parse_channel("--sweep", *v);
    s.from = parse_pulse("--sweep-from", p.value("--sweep-from").value_or("1000"));
    s.to = parse_pulse("--sweep-to", p.value("--sweep-to").value_or("2000"));
    s.step = parse_double("--sweep-step", p.value("--sweep-step").value_or("10"));
    s.dwell_ms = parse_double("--sweep-dwell-ms", p.value("--sweep-dwell-ms").value_or("40"));
    if (!(s.step > 0.0) || !(s.dwell_ms >= 0.0) || !(s.to > s.from)) {
      throw UsageError("--sweep needs --sweep-from < --sweep-to and a positive step");
    }
  }
  return s;
}

// The bus the tool drives and its clock: the register model with a simulated clock (no real
// waiting), or the real adapter (which throws with advice on failure) under the PCA9685 lock
// with steady_clock.
class BenchBus {
 public:
  BenchBus(const ArgParser& p, const std::string& device,
           const hal::linux_::LinuxI2cBusConfig& bus_config, double oscillator_hz)
      : start_(std::chrono::steady_clock::now()) {
    if (p.has("--mock")) {
      const double true_osc =
          parse_double("--mock-osc", p.value("--mock-osc").value_or(std::to_string(oscillator_hz)));
      chip_ = std::make_unique<hal::mock::MockPca9685>(true_osc);
      bus_ = chip_.get();
    } else {
      lock_ = take_lock(p, device, bus_config.address);
      linux_bus_ = std::make_unique<hal::linux_::LinuxI2cBus>(bus_config);
      bus_ = linux_bus_.get();
    }
  }
  hal::I2cBus& bus() { return *bus_; }
  // The register model (--mock), or null.
  const hal::mock::MockPca9685* model() const { return chip_.get(); }
  std::int64_t now_us() const {
    if (chip_) {
      return fake_now_us_;
    }
    return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() -
                                                                 start_)
        .count();
  }
  void sleep_us(std::int64_t us) {
    if (chip_) {
      fake_now_us_ += us;
      chip_->set_time_us(fake_now_us_);
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(us));
    }
  }

 private:
  std::unique_ptr<hal::mock::MockPca9685> chip_;
  std::unique_ptr<hal::linux_::DeviceLock> lock_;  // outlives the bus (declared first)
  std::unique_ptr<hal::linux_::LinuxI2cBus> linux_bus_;
  hal::I2cBus* bus_ = nullptr;
  std::int64_t fake_now_us_ = 0;
  std::chrono::steady_clock::time_point start_;
};

// Sweeps the channel up and back, then leaves it at the centre (added to the plan).
void run_sweep(drivers::Pca9685& driver, BenchBus& bus, Sweep& sweep, bool quiet,
               std::vector<ChannelSet>& plan) {
  auto step_to = [&](double us) {
    check(driver.set_pulse_us(sweep.channel, us), "sweep");
    ++sweep.steps;
    if (!quiet) {
      std::cout << "sweep ch " << sweep.channel << ": " << us << " us\n";
    }
    bus.sleep_us(static_cast<std::int64_t>(sweep.dwell_ms * 1000.0));
    (void)driver.step(bus.now_us());  // keep the health check going during long sweeps
  };
  for (double us = sweep.from; us <= sweep.to + 1e-9; us += sweep.step) {
    step_to(us);
  }
  for (double us = sweep.to - sweep.step; us >= sweep.from - 1e-9; us -= sweep.step) {
    step_to(us);
  }
  const double centre = (sweep.from + sweep.to) / 2;
  check(driver.set_pulse_us(sweep.channel, centre), "sweep");
  plan.push_back({sweep.channel, centre});
}

int run_pwm_locked(const std::vector<std::string>& args) {
  ArgParser p = pwm_parser();
  if (!p.parse(args)) {
    return 0;
  }
  std::vector<ChannelSet> sets;
  for (const std::string& v : p.values("--set")) {
    sets.push_back(parse_set(v));
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  const bool json_out = p.has("--json");
  const bool off = p.has("--off");
  if (off && (!sets.empty() || p.has("--sweep") || p.has("--neutral"))) {
    throw UsageError("--off cannot be combined with --set, --sweep or --neutral");
  }
  const std::optional<runtime::StopPathConfig> daemon = read_daemon_config(p);
  const hal::linux_::LinuxI2cBusConfig bus_config = read_bus(p, daemon);
  PwmRun run;
  // The node this run drives: the configuration's device, else /dev/i2c-<--bus>.
  run.device = bus_config.device_path.empty() ? "/dev/i2c-" + std::to_string(bus_config.bus)
                                              : bus_config.device_path;
  run.address = bus_config.address;
  run.config = read_chip(p, daemon);
  std::vector<ChannelSet> plan = read_plan(p, daemon, sets);
  run.sweep = read_sweep(p);

  BenchBus bus(p, run.device, bus_config, run.config.oscillator_hz);
  drivers::Pca9685 driver(bus.bus(), run.config);
  if (off) {
    const auto r = driver.all_off();
    if (!r.ok()) {
      throw std::runtime_error("ALL_LED_OFF_H write failed: " +
                               hal::describe_i2c_error(r.error_number));
    }
    if (json_out) {
      std::cout
          << json::Object().boolean("mock", bus.model() != nullptr).boolean("off", true).done()
          << "\n";
    } else {
      std::cout << "all outputs off (ALL_LED_OFF_H full-off)\n";
    }
    return 0;
  }
  drivers::bring_up_blocking(
      driver, [&bus] { return bus.now_us(); }, [&bus](std::int64_t us) { bus.sleep_us(us); });
  for (const ChannelSet& s : plan) {
    check(driver.set_pulse_us(s.channel, s.pulse_us), "channel " + std::to_string(s.channel));
  }
  if (run.sweep.channel >= 0) {
    run_sweep(driver, bus, run.sweep, json_out, plan);
  }
  run.report = pwm::last_pulses(plan);
  if (json_out) {
    pwm::print_json(driver, bus.model(), run);
  } else {
    pwm::print_text(driver, bus.model(), run);
  }
  return 0;
}

int run_pwm(const std::vector<std::string>& args) {
  try {
    return run_pwm_locked(args);
  } catch (const hal::linux_::DeviceBusyError& e) {
    std::cerr << "adpilot pwm: error: " << e.what() << "\n";
    return hal::linux_::DeviceBusyError::kExitCode;
  }
}

const Registration kReg{"pwm", "PCA9685 bench tool: set pulses, sweep, neutral, off (--mock)",
                        &run_pwm};

}  // namespace
}  // namespace adpilot::cli
