// adpilotd: the real-time controller daemon — on the car (systemd service) or, with --sim,
// against the simulated car (pty Marvelmind, mock PCA9685, scripted LCM neighbours).
#include <lcm/lcm-cpp.hpp>

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <string>
#include <vector>

#include "adpilot/args.hpp"
#include "adpilot/hal/linux/device_lock.hpp"
#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/fatal_neutral.hpp"
#include "adpilot/runtime/hardware_bridge.hpp"
#include "adpilot/runtime/journal_log.hpp"
#include "adpilot/runtime/realtime.hpp"
#include "adpilot/runtime/systemd_notify.hpp"
#include "adpilot/sim/run.hpp"
#include "adpilot/telemetry/auth.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace {

using namespace adpilot;

std::atomic<bool> g_stop{false};
volatile std::sig_atomic_t g_stop_signal = 0;
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void on_signal(int sig) {
  g_stop_signal = sig;
  g_stop.store(true);
}

// SIGTERM (systemctl stop), SIGINT (Ctrl-C), SIGHUP (a closed terminal, `systemctl kill -s HUP`;
// it does not reload the configuration) and SIGQUIT all end the loop at the top of the next tick,
// which leaves the outputs neutral. SIGPIPE is ignored: a write to a closed pipe or socket fails
// with EPIPE instead of killing the process with the car driving. The fatal
// signals are runtime::FatalNeutralGuard's.
void install_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (const int sig : {SIGTERM, SIGINT, SIGHUP, SIGQUIT}) {
    sigaction(sig, &sa, nullptr);
  }
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGPIPE, &ignore, nullptr);
}

const char* signal_name(int sig) {
  switch (sig) {
    case SIGTERM:
      return "SIGTERM";
    case SIGINT:
      return "SIGINT";
    case SIGHUP:
      return "SIGHUP";
    case SIGQUIT:
      return "SIGQUIT";
    default:
      return "";
  }
}

void report_stop_signal() {
  const int sig = g_stop_signal;
  if (sig != 0) {
    std::cerr << "adpilotd: " << signal_name(sig) << " received: stopping"
              << (sig == SIGHUP ? " (SIGHUP stops adpilotd, it does not reload the configuration)"
                                : "")
              << "\n";
  }
}

// systemd notifications from the loop: WATCHDOG=1 at most every quarter of WatchdogSec (well
// inside the half sd_watchdog_enabled(3) asks for), and only while the loop is healthy.
class SystemdAdapter final : public runtime::ServiceNotifier {
 public:
  explicit SystemdAdapter(runtime::MonotonicClock& clock) : clock_(clock) {}
  void ready() noexcept override { sd_.ready(); }
  void watchdog() noexcept override { sd_.watchdog_if_due(clock_.now_ns() / 1000); }
  void status(const char* text) noexcept override { sd_.status("%s", text); }
  void stopping() noexcept override { sd_.stopping(); }

 private:
  runtime::SystemdNotifier sd_;
  runtime::MonotonicClock& clock_;
};

int run_car(const runtime::DaemonConfig& config, const std::string& lock_dir) {
  install_signals();
  // Every line with its journald priority when stderr is the journal (systemd sets
  // $JOURNAL_STREAM), written from spdlog's own thread (runtime/journal_log.hpp).
  runtime::JournalLog log(config.runtime.log_level,
                          runtime::stream_is_journal(STDERR_FILENO, std::getenv("JOURNAL_STREAM")));
  // The fleet key is part of the configuration: a missing or too permissive key is refused
  // before any device is opened or locked (the Inbound reads it again when it is built).
  if (config.telemetry.auth.enabled) {
    (void)telemetry::load_key_file(config.telemetry.auth.key_file);  // throws with the reason
  }
  // One process per PCA9685, before anything else is touched: a second daemon
  // exits with DeviceBusyError::kExitCode naming the holder's PID.
  const hal::linux_::DeviceLock lock(
      {config.devices.i2c_device, config.devices.pca9685_address, lock_dir});
  if (!lock.warning().empty()) {
    log.write("adpilotd: warning: " + lock.warning());
  }
  // Real-time set-up first (before any thread exists, so mlockall covers everything).
  runtime::PosixRealtimeSyscalls sys;
  const runtime::RealtimeReport rt = runtime::apply_realtime_setup(config.runtime.realtime, sys);
  std::cerr << "real-time set-up:\n" << rt.to_string();
  lcm::LCM lcm(config.telemetry.url);
  telemetry::Telemetry telemetry(config.telemetry, lcm);
  std::string error;
  if (!lcm.good() || !telemetry.start(&error)) {
    log.write("telemetry unavailable (the car still drives): " +
              (lcm.good() ? error : "LCM could not start on " + config.telemetry.url));
  }
  runtime::HardwareBridge bridge(config);
  // Neutral on a crash: the same pulses as the daemon's own neutral and ExecStopPost=. Declared
  // after the bridge, so it is disarmed before the devices close.
  const runtime::NeutralOutput neutral[2] = {
      {config.devices.steering_channel, config.pwm.actuation.steering.centre_pulse_us},
      {config.devices.throttle_channel, config.pwm.actuation.esc.neutral_pulse_us}};
  const runtime::FatalNeutralGuard fatal(
      config.devices.i2c_device, config.devices.pca9685_address,
      runtime::make_fatal_neutral_plan(config.pwm.chip, neutral, 2));
  SystemdAdapter notifier(bridge.clock());
  runtime::Daemon daemon(config, bridge, &telemetry, &notifier);
  runtime::DaemonOptions options;
  options.stop = &g_stop;
  options.log = [&log](const std::string& line) { log.write(line); };
  const runtime::DaemonResult r = daemon.run(options);
  telemetry.stop();
  report_stop_signal();
  log.write("adpilotd: stopping: " + r.reason + " after " + std::to_string(r.ticks) +
            " ticks; outputs neutral");
  if (log.dropped() > 0) {
    std::cerr << "adpilotd: " << log.dropped() << " log lines were lost to a full queue\n";
  }
  return r.exit_code;
}

int run_sim(const runtime::DaemonConfig& config, const cli::ArgParser& args) {
  sim::SimRunOptions options;
  if (auto v = args.value("--ticks")) {
    const long n = cli::parse_long("--ticks", *v);
    if (n < 1) {
      throw cli::UsageError("--ticks: at least 1");
    }
    options.max_ticks = static_cast<std::uint64_t>(n);
  }
  if (auto v = args.value("--realtime-factor")) {
    options.realtime_factor = cli::parse_double("--realtime-factor", *v);
    if (options.realtime_factor < 0.0) {
      throw cli::UsageError("--realtime-factor: 0 (as fast as possible) or more");
    }
  }
  if (auto v = args.value("--lcm-url")) {
    options.lcm_url = *v;
  }
  if (auto v = args.value("--csv")) {
    options.csv_path = *v;
  }
  const bool quiet = args.has("--quiet");
  options.log = [quiet](const std::string& line) {
    if (!quiet) {
      std::cerr << line << "\n";
    }
  };
  options.stop = &g_stop;
  install_signals();
  std::cout << "adpilotd --sim: running " << config.source_path << std::endl;  // flushed: READY
  const sim::SimRunResult r = sim::run_simulation(config, options);
  report_stop_signal();
  std::cout << sim::format_summary(r);
  if (auto v = args.value("--summary")) {
    std::ofstream f(*v);
    f << sim::format_summary(r);
  }
  return r.daemon.exit_code;
}

// The command line of adpilotd.
cli::ArgParser daemon_parser() {
  cli::ArgParser args(
      "adpilotd", "[--config FILE] [--check-config FILE] [--sim [FILE]] [options]",
      "The adpilot controller daemon: Marvelmind position + IMU -> Kalman filter -> gap checker\n"
      "and lane-change manoeuvre -> u = -K(speed) x learned by data-driven ADP -> PCA9685\n"
      "servo/ESC pulses, with LCM telemetry. On the car it runs as the systemd service\n"
      "adpilotd.service; with --sim it runs unchanged against a simulated car.\n\n"
      "Signals: SIGTERM, SIGINT, SIGHUP and SIGQUIT stop the loop with the outputs neutral\n"
      "(SIGHUP stops, it does not reload the configuration: restart the unit after an edit);\n"
      "SIGPIPE is ignored. On SIGSEGV, SIGBUS, SIGFPE, SIGILL or SIGABRT (the watchdog's\n"
      "kill) the neutral pulses are written to the PCA9685 before the process dies of it.\n"
      "Only one process drives a PCA9685: the i2c-dev node is flock'ed and the lock file\n"
      "pca9685-i2c-N-0xNN.lock in --lock-dir holds the PID.\n"
      "Exit status: 0 stopped or finished, 1 configuration or setup error, 2 usage error,\n"
      "3 a fault with safety.on_fault: exit, 4 the PCA9685 is in use by another process.");
  args.add_option("--config", "FILE", "configuration (default /etc/adpilot/adpilot.yaml)");
  args.add_option("--check-config", "FILE", "validate FILE, print what it configures, exit 0/1");
  args.add_option("--lock-dir", "DIR",
                  "directory of the PCA9685 lock file (default $RUNTIME_DIRECTORY, else "
                  "/run/adpilot); not with --sim");
  args.add_flag("--sim", "simulated car: FILE (positional, default config/sim.yaml) needs sim:");
  args.add_option("--ticks", "N", "--sim: stop after N ticks (default: sim.duration_s)");
  args.add_option("--realtime-factor", "F",
                  "--sim: simulated s per wall s, 0 = as fast as possible");
  args.add_option("--lcm-url", "URL",
                  "--sim: LCM provider instead of telemetry.url (e.g. memq://)");
  args.add_option("--csv", "FILE", "--sim: per-tick trajectory CSV (tools/plot_daemon_sim.py)");
  args.add_option("--scenario", "FILE", "--sim: scenario file instead of sim.scenario");
  args.add_option(
      "--learning-state", "WHICH",
      "--sim: learn from the estimator (estimate, as on the car) or the simulated truth");
  args.add_option("--feedback", "WHICH",
                  "lane controller: state (u = -K x) or output (u = -K~ z, outputs only; its "
                  "history needs ticks t_s apart: runtime.tick_sync becomes grid)");
  args.add_option("--gains", "FILE",
                  "gain file instead of storage.gains_path (output_gains_path with output "
                  "feedback)");
  args.add_option("--summary", "FILE", "--sim: also write the summary to FILE");
  args.add_flag("--quiet", "--sim: do not print the decision log while running");
  return args;
}

// The configuration this run uses: the file (positional, --config, or the default for the car
// or the simulator), with the command line's overrides and their checks applied.
runtime::DaemonConfig run_config(const cli::ArgParser& args) {
  const bool sim = args.has("--sim");
  std::string path = sim ? "config/sim.yaml" : "/etc/adpilot/adpilot.yaml";
  if (auto v = args.value("--config")) {
    path = *v;
  }
  if (!args.positionals().empty()) {
    if (args.positionals().size() > 1 || args.has("--config")) {
      throw cli::UsageError("one configuration file only");
    }
    path = args.positionals().front();
  }
  runtime::DaemonConfig config = runtime::load_daemon_config(path);
  if (auto v = args.value("--feedback")) {
    if (*v == "state") {
      config.control.feedback = runtime::ControlConfig::Feedback::kState;
    } else if (*v == "output") {
      config.control.feedback = runtime::ControlConfig::Feedback::kOutput;
      config.runtime.tick_sync = runtime::RuntimeConfig::TickSync::kGrid;
    } else {
      throw cli::UsageError("--feedback: state or output, not '" + *v + "'");
    }
  }
  if (auto v = args.value("--gains")) {
    (config.control.feedback == runtime::ControlConfig::Feedback::kOutput
         ? config.storage.output_gains_path
         : config.storage.gains_path) = *v;
  }
  const bool sim_only = args.has("--scenario") || args.has("--learning-state") ||
                        args.has("--ticks") || args.has("--realtime-factor") ||
                        args.has("--lcm-url") || args.has("--csv") || args.has("--summary") ||
                        args.has("--quiet");
  if (!sim && sim_only) {
    throw cli::UsageError(
        "--scenario, --learning-state, --ticks, --realtime-factor, --lcm-url, "
        "--csv, --summary and --quiet need --sim");
  }
  if (sim && args.has("--lock-dir")) {
    throw cli::UsageError("--lock-dir is for the car: --sim drives no PCA9685");
  }
  if (sim && !config.sim) {
    throw cli::UsageError(path + " has no `sim:` section: it is a car configuration");
  }
  if (auto v = args.value("--scenario")) {
    runtime::load_scenario(*v, config);
  }
  if (auto v = args.value("--learning-state")) {
    if (*v == "truth") {
      config.sim->learning_state = runtime::SimConfig::LearningState::kTruth;
      config.runtime.tick_sync = runtime::RuntimeConfig::TickSync::kGrid;  // states t_s apart
    } else if (*v == "estimate") {
      config.sim->learning_state = runtime::SimConfig::LearningState::kEstimate;
    } else {
      throw cli::UsageError("--learning-state: estimate or truth, not '" + *v + "'");
    }
  }
  return config;
}

}  // namespace

int main(int argc, char* argv[]) {
  cli::ArgParser args = daemon_parser();
  try {
    const std::vector<std::string> list(argv + 1, argv + argc);
    if (!args.parse(list)) {
      return 0;
    }
    if (auto file = args.value("--check-config")) {
      const runtime::DaemonConfig config = runtime::load_daemon_config(*file);
      std::string text = runtime::describe(config);
      if (!text.empty() && text.back() != '\n') {
        text += '\n';
      }
      std::cout << *file << ": OK\n" << text;
      return 0;
    }
    const runtime::DaemonConfig config = run_config(args);
    return args.has("--sim")
               ? run_sim(config, args)
               : run_car(config,
                         args.value("--lock-dir").value_or(hal::linux_::default_lock_dir()));
  } catch (const cli::UsageError& e) {
    std::cerr << "adpilotd: error: " << e.what() << "\n(try adpilotd --help)\n";
    return 2;
  } catch (const hal::linux_::DeviceBusyError& e) {
    std::cerr << "adpilotd: " << e.what() << "\n";
    return hal::linux_::DeviceBusyError::kExitCode;
  } catch (const runtime::ConfigError& e) {
    std::cerr << "adpilotd: configuration error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "adpilotd: " << e.what() << "\n";
    return 1;
  }
}
