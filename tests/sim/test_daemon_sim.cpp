// Integration tests of the daemon against the simulated car. The unchanged
// Daemon loop reads real Marvelmind frames from a pty, writes the mock PCA9685 whose pulses steer
// the simulated car, and receives the scripted neighbours over LCM (memq:// here, so no network
// is needed). Runs are bounded (scenario duration or a tick count) and deterministic: the
// simulator waits for delivery before time moves on, and its noise is seeded.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/math/state_reconstruction.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/raw_window_file.hpp"
#include "adpilot/runtime/window_learning_config.hpp"
#include "adpilot/sim/run.hpp"
#include "adpilot/telemetry/telemetry.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace {

using namespace adpilot;
using runtime::DaemonConfig;
using sim::SimRunOptions;
using sim::SimRunResult;

DaemonConfig sim_config(const std::string& gains_path, const std::string& scenario) {
  DaemonConfig c = runtime::load_daemon_config(adpilot::test::config_dir() + "/sim.yaml");
  runtime::load_scenario(adpilot::test::config_dir() + "/scenarios/" + scenario, c);
  c.storage.gains_path = gains_path;
  c.telemetry.url = "memq://";
  c.sim->learning_state = runtime::SimConfig::LearningState::kTruth;
  return c;
}

// As on the car: the learner gets the estimator's states, the fixes have the Marvelmind's
// ±2 cm and the gyro 0.01 rad/s of noise (seeded).
void on_car_sensors(DaemonConfig& c) {
  c.sim->learning_state = runtime::SimConfig::LearningState::kEstimate;
  c.sim->position_noise_m = 0.02;
  c.sim->gyro_noise_radps = 0.01;
}

bool log_has(const SimRunResult& r, const std::string& text) {
  for (const std::string& line : r.log) {
    if (line.find(text) != std::string::npos) {
      return true;
    }
  }
  return false;
}

// The neutral pulses as the PCA9685 emits them: the calibrated neutral rounded to whole counts
// (4.88 µs at 50 Hz), so within one count of the configuration's value.
void require_neutral(const DaemonConfig& c, double steering_us, double throttle_us) {
  const double count_us = drivers::pca9685::count_duration_us(
      drivers::pca9685::prescale_for(c.pwm.chip.frequency_hz, c.pwm.chip.oscillator_hz),
      c.pwm.chip.oscillator_hz);
  REQUIRE(std::abs(steering_us - c.pwm.actuation.steering.centre_pulse_us) <= count_us);
  REQUIRE(std::abs(throttle_us - c.pwm.actuation.esc.neutral_pulse_us) <= count_us);
}

// K* of the simulated car at `speed_mps` by model-based policy iteration (Algorithm 1), the
// independent truth for the data-driven learner inside the daemon.
model::LateralModel car_model(const DaemonConfig& c, double speed_mps) {
  model::LateralParams p = c.vehicle;
  p.speed_mps = speed_mps;
  p.sample_time_s = c.control.sample_time_s;
  return model::zoh_lateral_model(p);
}

// The state cost defaults to Q = I (config/sim.yaml: q_diag all 1), R = 1.
Eigen::Matrix<double, 1, 4> k_star(const DaemonConfig& c, double speed_mps,
                                   const Eigen::MatrixXd& q = Eigen::MatrixXd::Identity(4, 4)) {
  const model::LateralModel m = car_model(c, speed_mps);
  const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(1, 1);
  math::PolicyIterationOptions o;
  o.epsilon = 1e-13;
  o.max_iterations = 200;
  const auto pi = math::policy_iteration(m.a, m.b, q, r, c.control.k0, o);
  REQUIRE(math::dare_residual(m.a, m.b, q, r, pi.p) < 1e-8);
  return Eigen::Matrix<double, 1, 4>(pi.k);
}

}  // namespace

TEST_CASE("the daemon learns K* of the simulated car in 100 steps and then changes lane",
          "[daemon][sim]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  REQUIRE(c.control.learning_samples == 100);
  const SimRunResult r = sim::run_simulation(c, SimRunOptions{});
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.bins.size() >= 1);
  const sim::SimBinReport& b0 = r.bins[0];
  REQUIRE(b0.learned);
  REQUIRE(b0.attempts == 1);
  // The simulated car ran at the speed its quantised throttle pulse gives (0.2903 m/s for a
  // 0.3 m/s request: one PCA9685 count is 0.035 m/s of this ESC calibration); K* there.
  REQUIRE(b0.speed_mps == Approx(0.3).margin(0.02));
  const Eigen::Matrix<double, 1, 4> ks = k_star(c, b0.speed_mps);
  // Noise-free data from the exact ZOH plant with the applied (quantised) steering: the learner
  // inside the daemon recovers K* to round-off (measured 5e-14).
  REQUIRE((b0.k - ks).norm() / ks.norm() < 1e-8);
  REQUIRE(b0.j_k < b0.j_k0);
  REQUIRE(log_has(r, "learning in speed bin 0: ok"));
  REQUIRE(log_has(r, "request change_left: accepted"));
  REQUIRE(r.change_completed);
  REQUIRE_FALSE(r.aborted);
  REQUIRE(r.final_target_lane == 1);
  REQUIRE(r.final_lane == 1);
  // After the change the car follows at 0.5 m/s (driving type 2) and learns that bin too.
  REQUIRE(r.bins.size() >= 2);
  REQUIRE(r.bins[1].learned);
  const Eigen::Matrix<double, 1, 4> ks1 = k_star(c, r.bins[1].speed_mps);
  REQUIRE((r.bins[1].k - ks1).norm() / ks1.norm() < 1e-8);
  REQUIRE(r.sim.serial_delivery_timeouts == 0);
  REQUIRE(r.sim.neighbour_delivery_timeouts == 0);
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);
}

TEST_CASE("the lane change aborts when the target-lane follower closes the gap mid-change",
          "[daemon][sim]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "abort.yaml");
  const SimRunResult r = sim::run_simulation(c, SimRunOptions{});
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.bins[0].learned);
  REQUIRE(log_has(r, "request change_left: accepted"));
  REQUIRE(r.aborted);
  REQUIRE(log_has(r, "(abort: ft_gap)"));
  REQUIRE_FALSE(r.change_completed);
  REQUIRE(r.final_target_lane == 0);  // back in the original lane
  REQUIRE(r.final_lane == 0);
  // The follower speeded up only after the car had left its lane centre (the scenario's
  // trigger), so the change had started and was running when the gap closed.
  REQUIRE(r.sim.trigger_time_ns > 0);
  REQUIRE(r.change_ticks > 0);
}

namespace {

// A bridge around the simulator whose serial input can be cut (the Marvelmind modem unplugged,
// or the beacons losing the hedgehog): everything else goes through unchanged.
class CuttableBridge final : public runtime::Bridge {
 public:
  explicit CuttableBridge(sim::SimBridge& sim) : sim_(sim), stream_(*this) {}
  runtime::MonotonicClock& clock() override { return sim_.clock(); }
  std::int64_t epoch_us(std::int64_t ns) const override { return sim_.epoch_us(ns); }
  hal::ByteStream& serial() override { return stream_; }
  bool serial_waits() const override { return sim_.serial_waits(); }
  hal::I2cBus& i2c() override { return sim_.i2c(); }
  bool cut = false;

 private:
  class Stream final : public hal::ByteStream {
   public:
    explicit Stream(CuttableBridge& b) : b_(b) {}
    hal::ReadResult read(std::uint8_t* data, std::size_t capacity,
                         int timeout_ms) noexcept override {
      if (b_.cut) {
        return {};  // kTimeout: nothing arrives
      }
      return b_.sim_.serial().read(data, capacity, timeout_ms);
    }

   private:
    CuttableBridge& b_;
  };
  sim::SimBridge& sim_;
  Stream stream_;
};

}  // namespace

TEST_CASE("outputs go neutral within the stale limit after position data stops",
          "[daemon][sim][failsafe]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  const bool exit_on_fault = GENERATE(false, true);
  c.safety.on_fault =
      exit_on_fault ? runtime::SafetyConfig::OnFault::kExit : runtime::SafetyConfig::OnFault::kHold;
  // Also with fix-synchronous ticks: the wait for a fix that never comes ends at its margin,
  // and the ticks go back to the grid once the stream is silent.
  const bool fix = GENERATE(false, true);
  if (fix) {
    c.sim->learning_state = runtime::SimConfig::LearningState::kEstimate;
    c.runtime.tick_sync = runtime::RuntimeConfig::TickSync::kFix;
  }
  INFO("on_fault exit " << exit_on_fault << ", fix-synchronous " << fix);
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  telemetry::Telemetry telemetry(c.telemetry, lcm);
  REQUIRE(telemetry.start());
  sim::SimBridge sim(c, &lcm, sim::inbound_handled(telemetry));
  CuttableBridge bridge(sim);
  runtime::Daemon daemon(c, bridge, &telemetry, nullptr);
  constexpr std::uint64_t kCutTick = 60;  // engaged and driving at 0.3 m/s by then
  const auto stale_ticks = static_cast<std::uint64_t>(
      std::ceil(static_cast<double>(c.safety.position_stale_us) / 1e6 / c.control.sample_time_s));
  std::uint64_t neutral_tick = 0;
  double cut_s = 0.0, neutral_s = 0.0;
  bool driving_before_cut = false, placed_before_cut = false;
  daemon.set_tick_observer([&](const runtime::Daemon& d) {
    const std::uint64_t t = d.counters().ticks;
    const double throttle = sim.pca().pulse_us(c.devices.throttle_channel);
    if (t == kCutTick) {
      driving_before_cut =
          d.controller().output().engaged && throttle > c.pwm.actuation.esc.neutral_pulse_us + 20.0;
      placed_before_cut = d.fix_sync() != nullptr && d.fix_sync()->placed();
      bridge.cut = true;
      cut_s = sim.sim_time_s();
    }
    if (t > kCutTick && neutral_tick == 0 &&
        std::abs(throttle - c.pwm.actuation.esc.neutral_pulse_us) < 5.0 &&
        std::abs(sim.pca().pulse_us(c.devices.steering_channel) -
                 c.pwm.actuation.steering.centre_pulse_us) < 5.0) {
      neutral_tick = t;
      neutral_s = sim.sim_time_s();
    }
  });
  runtime::DaemonOptions o;
  o.finished = &sim.finished();
  o.state_reference = &sim;
  o.max_ticks = kCutTick + 3 * stale_ticks;
  std::vector<std::string> log;
  o.log = [&log](const std::string& line) { log.push_back(line); };
  const runtime::DaemonResult r = daemon.run(o);
  telemetry.stop();
  REQUIRE(driving_before_cut);
  REQUIRE(placed_before_cut == fix);
  REQUIRE(neutral_tick > kCutTick);
  // Stated bound: neutral on the first tick whose fix is older than safety.position_stale_us
  // (300 ms = 4 ticks at 83 ms), counted from the last fix read before the cut — in time for
  // both (fix-synchronous ticks may be 62.5 ms apart), in ticks on the grid.
  CHECK(neutral_s - cut_s <=
        static_cast<double>(c.safety.position_stale_us) / 1e6 + c.control.sample_time_s + 1e-9);
  if (!fix) {
    REQUIRE(neutral_tick - kCutTick <= stale_ticks + 1);
  }
  bool fault_logged = false;
  for (const std::string& line : log) {
    fault_logged = fault_logged || line.find("FAULT position stale") != std::string::npos;
  }
  REQUIRE(fault_logged);
  require_neutral(c, sim.pca().pulse_us(c.devices.steering_channel),
                  sim.pca().pulse_us(c.devices.throttle_channel));
  if (exit_on_fault) {
    REQUIRE(r.exit_code == 3);  // systemd's Restart=on-failure takes it from here
  } else {
    REQUIRE(r.exit_code == 0);
    REQUIRE(r.ticks == kCutTick + 3 * stale_ticks);  // held neutral until the tick limit
  }
}

TEST_CASE("the watchdog is fed by every tick, also while a sensor outage holds neutral",
          "[daemon][sim][failsafe][systemd]") {
  // Before: pings stopped during any fault, so each outage longer than WatchdogSec (1 s) became
  // a SIGABRT and a restart, and 5 of them in 60 s left the unit failed with the car parked.
  struct CountingNotifier final : runtime::ServiceNotifier {
    void watchdog() noexcept override { ++pings; }
    std::uint64_t pings = 0;
  };
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.safety.on_fault = runtime::SafetyConfig::OnFault::kHold;
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  telemetry::Telemetry telemetry(c.telemetry, lcm);
  REQUIRE(telemetry.start());
  sim::SimBridge sim(c, &lcm, sim::inbound_handled(telemetry));
  CuttableBridge bridge(sim);
  CountingNotifier notifier;
  runtime::Daemon daemon(c, bridge, &telemetry, &notifier);
  constexpr std::uint64_t kCutTick = 60;
  constexpr std::uint64_t kTicks = kCutTick + 40;  // 3.3 s of outage: over 3 WatchdogSec
  std::uint64_t faulted_ticks = 0;
  bool pings_per_tick = true;
  daemon.set_tick_observer([&](const runtime::Daemon& d) {
    const std::uint64_t t = d.counters().ticks;
    if (t == kCutTick) {
      bridge.cut = true;
    }
    if ((d.controller().output().active_faults & control::fault::kPositionStale) != 0) {
      ++faulted_ticks;
    }
    pings_per_tick = pings_per_tick && notifier.pings == t;  // one ping per completed tick
  });
  runtime::DaemonOptions o;
  o.finished = &sim.finished();
  o.state_reference = &sim;
  o.max_ticks = kTicks;
  o.log = [](const std::string&) {};
  const runtime::DaemonResult r = daemon.run(o);
  telemetry.stop();
  REQUIRE(r.exit_code == 0);
  REQUIRE(faulted_ticks >= kTicks - kCutTick - 5);  // held neutral for the whole outage
  CHECK(pings_per_tick);
  CHECK(notifier.pings == kTicks);
}

TEST_CASE("a stop request (SIGTERM's flag) ends the run with neutral outputs",
          "[daemon][sim][failsafe]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  std::atomic<bool> stop{false};
  SimRunOptions o;
  o.stop = &stop;
  double throttle_at_stop = 0.0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& sim) {
    if (d.counters().ticks == 80) {
      throttle_at_stop = sim.pca().pulse_us(c.devices.throttle_channel);
      stop.store(true);
    }
  };
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(throttle_at_stop > c.pwm.actuation.esc.neutral_pulse_us + 20.0);  // it was driving
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.daemon.reason.find("signal") != std::string::npos);
  REQUIRE(r.daemon.ticks == 80);  // the flag is read at the top of the next tick
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);
}

TEST_CASE("adpilotd --sim exits 0 with neutral outputs on SIGTERM", "[daemon][sim][process]") {
  test::TempDir dir;
  const std::string bin = std::string(ADPILOT_BINARY_DIR) + "/apps/adpilotd";
  const std::string summary = dir.path() + "/summary.txt";
  int out[2];
  REQUIRE(pipe(out) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    dup2(out[1], STDOUT_FILENO);
    close(out[0]);
    close(out[1]);
    const std::string gains = dir.path() + "/gains.txt";
    const std::string config = adpilot::test::config_dir() + "/sim.yaml";
    // Real time so that the signal lands while the car is driving.
    execl(bin.c_str(), bin.c_str(), "--sim", config.c_str(), "--lcm-url", "memq://", "--gains",
          gains.c_str(), "--realtime-factor", "1", "--quiet", "--summary", summary.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  // Wait for the daemon to say it is running (its first line), then send SIGTERM.
  std::string first;
  char ch = 0;
  while (read(out[0], &ch, 1) == 1 && ch != '\n') {
    first += ch;
  }
  REQUIRE(first.find("running") != std::string::npos);
  REQUIRE(kill(pid, SIGTERM) == 0);
  std::string rest;
  char buf[4096];
  ssize_t n = 0;
  while ((n = read(out[0], buf, sizeof buf)) > 0) {
    rest.append(buf, static_cast<std::size_t>(n));
  }
  close(out[0]);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  INFO(rest);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  REQUIRE(rest.find("stop requested (signal)") != std::string::npos);
  REQUIRE(rest.find("outputs at exit: steering 1498 us, throttle 1498 us") != std::string::npos);
}

TEST_CASE("learned gains survive a restart, and the next run starts with them",
          "[daemon][sim][gains]") {
  test::TempDir dir;
  const std::string gains = dir.path() + "/gains.txt";
  const DaemonConfig c = sim_config(gains, "learn_and_change.yaml");
  SimRunOptions first_run;
  first_run.max_ticks = 170;  // learning in bin 0 at tick 142, its 1.5 s trial by 161
  const SimRunResult a = sim::run_simulation(c, first_run);
  REQUIRE(a.bins[0].learned);
  REQUIRE(a.counters.gains_saved >= 1);

  SimRunOptions second_run;
  second_run.max_ticks = 170;  // learning at tick ~142, then the 1.5 s trial
  const SimRunResult b = sim::run_simulation(c, second_run);
  INFO(sim::format_summary(b));
  REQUIRE(log_has(b, "gains loaded from " + gains + " (1 learned bins)"));
  REQUIRE_FALSE(log_has(b, "learning in speed bin 0"));  // nothing to learn again
  REQUIRE(b.bins[0].learned);
  REQUIRE(b.bins[0].k == a.bins[0].k);  // 17 significant digits round-trip exactly
  // ... and with the learned gain from the first tick the change starts right away.
  REQUIRE(log_has(b, "request change_left: accepted"));
}

TEST_CASE("a gain accepted on the last tick before a stop is in the file after the run",
          "[daemon][sim][gains]") {
  test::TempDir dir;
  const std::string gains = dir.path() + "/gains.txt";
  const DaemonConfig c = sim_config(gains, "learn_and_change.yaml");
  std::atomic<bool> stop{false};
  SimRunOptions o;
  o.stop = &stop;
  std::uint64_t accepted_tick = 0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge&) {
    if (d.controller().output().gain_accepted) {
      accepted_tick = d.counters().ticks;
      stop.store(true);  // the loop ends before the next tick: the saver may not have run yet
    }
  };
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(accepted_tick > 0);
  REQUIRE(r.daemon.ticks == accepted_tick);
  REQUIRE(r.bins[0].learned);
  runtime::GainStore file(gains, c.control.speed_bin_edges_mps,
                          std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4));
  REQUIRE(file.load().status == runtime::GainLoadResult::Status::kLoaded);
  REQUIRE(file.is_learned(0));
  for (int i = 0; i < 4; ++i) {
    REQUIRE(file.gain_for_bin(0)[static_cast<std::size_t>(i)] == r.bins[0].k(0, i));
  }
}

TEST_CASE("a corrupt gain file is reported and ignored, then replaced by a valid one",
          "[daemon][sim][gains]") {
  test::TempDir dir;
  const std::string gains = dir.path() + "/gains.txt";
  {
    std::ofstream f(gains);
    f << "adpilot-gains\nversion=1\ngain_size=4\nbin.0=1,2,3\ncrc32=0xdeadbeef\n";
  }
  const DaemonConfig c = sim_config(gains, "learn_and_change.yaml");
  SimRunOptions o;
  o.max_ticks = 170;  // learning at tick ~142, then the 1.5 s trial
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(log_has(r, "gain file IGNORED, using K0: " + gains));
  REQUIRE(r.bins[0].learned);  // learnt from scratch
  runtime::GainStore check(gains, c.control.speed_bin_edges_mps,
                           std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4));
  REQUIRE(check.load().status == runtime::GainLoadResult::Status::kLoaded);
  REQUIRE(check.is_learned(0));
}

TEST_CASE("the loop makes no heap allocation per tick after start-up", "[daemon][sim][rt]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  const bool output = GENERATE(false, true);  // state feedback, output feedback (Algorithm 4)
  // From the true states (Algorithm 2 / 4 in the loop), or from the window (the helper's result
  // handed back to the loop) with sensor noise, as on the car.
  const bool window = GENERATE(false, true);
  // Fix-synchronous ticks (runtime.tick_sync: fix; state feedback from the window only). The
  // wait for the fix is part of the sleep (outside the bracket: the simulator advances its world
  // in it); InputStage::await_fix is allocation-free by the input stage's own test, and the
  // samples it hands over early go through Daemon::feed, which the grid cases bracket (there
  // every sample is fed in the tick).
  const bool fix = GENERATE(false, true);
  if (fix && (output || !window)) {
    return;
  }
  if (fix) {
    c.runtime.tick_sync = runtime::RuntimeConfig::TickSync::kFix;
  }
  if (output) {
    c.control.feedback = runtime::ControlConfig::Feedback::kOutput;
    c.storage.output_gains_path = dir.path() + "/gains-output.txt";
  }
  if (window) {
    on_car_sensors(c);
  }
  INFO("output feedback: " << output << ", from the window: " << window << ", fix-sync: " << fix);
  // The counter sees allocations on the loop thread (proved on one tick below); the simulator's
  // own work (LCM publish, expm for a new speed) happens during the sleep, outside the bracket.
  std::unique_ptr<adpilot::alloc::AllocationCounter> counter;
  std::size_t in_ticks = 0;
  std::uint64_t ticks = 0;
  std::size_t probe = 0;
  bool learning_tick_seen = false, change_seen = false;
  SimRunOptions o;
  o.on_tick_begin = [&](const runtime::Daemon&, sim::SimBridge&) {
    counter = std::make_unique<adpilot::alloc::AllocationCounter>();
  };
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge&) {
    const control::ControllerOutput& out = d.controller().output();
    learning_tick_seen = learning_tick_seen || out.learning_event;
    change_seen = change_seen || out.manoeuvre.phase == safety::Phase::kChangeLane;
    if (d.counters().ticks == 5) {
      std::vector<double> v;  // the probe: must be seen (a new/delete pair may be elided)
      v.reserve(8);
      probe = counter->count();
    } else if (d.counters().ticks > 1) {
      in_ticks += counter->count();
      ++ticks;
    }
    counter.reset();
  };
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(probe == 1);
  REQUIRE(learning_tick_seen);  // the ticks included policy iteration ...
  REQUIRE(change_seen);         // ... and the lane change
  REQUIRE(ticks > 500);
  REQUIRE(in_ticks == 0);
  REQUIRE(r.counters.events_dropped == 0);
}

TEST_CASE("an LCM operator command requests the lane change, STOP disengages",
          "[daemon][sim][lcm]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.sim->requests.clear();  // no scripted request: only the operator's
  c.schedule.clear();
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  telemetry::Telemetry telemetry(c.telemetry, lcm);
  REQUIRE(telemetry.start());
  sim::SimBridge sim(c, &lcm, sim::inbound_handled(telemetry));
  runtime::Daemon daemon(c, sim, &telemetry, nullptr);
  const std::string channel = c.telemetry.inputs[telemetry::index(telemetry::Input::kCommand)];
  auto send = [&](std::int8_t command, std::int64_t seq) {
    adpilot::operator_command_t m{};
    m.utime = sim.epoch_us(sim.now_ns());
    m.seq = seq;
    m.target_vehicle_id = c.telemetry.limits.own_vehicle_id;
    m.command = command;
    lcm.publish(channel, &m);
  };
  std::uint64_t sent_left = 0, sent_stop = 0, changed = 0, stopped = 0;
  daemon.set_tick_observer([&](const runtime::Daemon& d) {
    const std::uint64_t t = d.counters().ticks;
    const control::ControllerOutput& o = d.controller().output();
    if (sent_left == 0 && d.controller().learning_settled() && o.engaged) {
      send(adpilot::operator_command_t::COMMAND_LANE_CHANGE_LEFT, 1);
      sent_left = t;
    }
    if (changed == 0 && o.manoeuvre.phase == safety::Phase::kChangeLane) {
      changed = t;
    }
    if (changed != 0 && sent_stop == 0 && t == changed + 12) {
      send(adpilot::operator_command_t::COMMAND_STOP, 2);
      sent_stop = t;
    }
    if (sent_stop != 0 && stopped == 0 && !o.engaged) {
      stopped = t;
    }
  });
  runtime::DaemonOptions o;
  o.finished = &sim.finished();
  o.state_reference = &sim;
  o.max_ticks = 320;
  o.log = [](const std::string&) {};
  const runtime::DaemonResult r = daemon.run(o);
  telemetry.stop();
  REQUIRE(r.exit_code == 0);
  REQUIRE(sent_left > 0);
  REQUIRE(changed > sent_left);  // the command arrives through the telemetry thread
  REQUIRE(daemon.counters().commands == 2);
  REQUIRE(stopped > sent_stop);
  REQUIRE(sim.pca().pulse_us(c.devices.throttle_channel) ==
          Approx(c.pwm.actuation.esc.neutral_pulse_us).margin(5.0));
  REQUIRE_FALSE(daemon.controller().output().engaged);  // STOP holds until an ENGAGE
}

TEST_CASE("an I2C failure raises the fault, once the bus is back the outputs are neutral",
          "[daemon][sim][failsafe]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.safety.on_fault = runtime::SafetyConfig::OnFault::kHold;
  SimRunOptions o;
  o.max_ticks = 120;
  constexpr std::uint64_t kFailTick = 60, kRecoverTick = 70;
  bool driving = false, neutral_after = false;
  std::uint32_t faults_seen = 0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& sim) {
    const std::uint64_t t = d.counters().ticks;
    if (t == kFailTick) {
      driving = sim.pca().pulse_us(c.devices.throttle_channel) >
                c.pwm.actuation.esc.neutral_pulse_us + 20.0;
      sim.pca().fail_all(EIO);  // the board's cable pulled
    }
    if (t > kFailTick && t < kRecoverTick) {
      faults_seen |= d.controller().output().active_faults;
    }
    if (t == kRecoverTick) {
      sim.pca().clear_faults();
    }
    // A few ticks after the bus is back: the driver has re-initialised the chip if needed and
    // the loop is writing neutral (disengaged until the faults have been clear for 1 s).
    if (t == kRecoverTick + 4) {
      neutral_after = std::abs(sim.pca().pulse_us(c.devices.throttle_channel) -
                               c.pwm.actuation.esc.neutral_pulse_us) < 5.0 &&
                      std::abs(sim.pca().pulse_us(c.devices.steering_channel) -
                               c.pwm.actuation.steering.centre_pulse_us) < 5.0 &&
                      !d.controller().output().engaged;
    }
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(driving);
  REQUIRE((faults_seen & control::fault::kI2c) != 0);
  REQUIRE(log_has(r, "FAULT i2c"));
  REQUIRE(neutral_after);
  REQUIRE(r.counters.pwm_write_failures >= static_cast<std::uint64_t>(c.safety.i2c_failure_limit));
  REQUIRE(r.daemon.exit_code == 0);
}

TEST_CASE("depth scenario: an obstacle ahead with the left lane clear makes the car change left",
          "[daemon][sim][depth]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "depth_change.yaml");
  REQUIRE(c.depth.enabled);
  REQUIRE(c.sim->requests.empty());  // nobody asks for the change: the camera does
  const SimRunResult r = sim::run_simulation(c, SimRunOptions{});
  INFO(sim::format_summary(r));
  REQUIRE(r.sim.depth_messages > 0);
  REQUIRE(r.depth_requests == 1);
  REQUIRE(log_has(r, "depth: obstacle ahead, left lane clear"));
  REQUIRE(r.change_completed);
  REQUIRE(r.final_lane == 1);
  REQUIRE_FALSE(r.emergency_stopped);
}

TEST_CASE("depth scenario: an obstacle in the new lane is an emergency stop to neutral",
          "[daemon][sim][depth]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "depth_stop.yaml");
  double speed_at_end = 1.0;
  SimRunOptions o;
  o.on_tick = [&](const runtime::Daemon&, sim::SimBridge& sim) {
    speed_at_end = sim.true_speed_mps();
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.depth_requests == 1);
  REQUIRE(r.final_lane == 1);
  REQUIRE(r.emergency_stopped);
  REQUIRE(log_has(r, "EMERGENCY STOP"));
  REQUIRE(speed_at_end < 0.01);  // the car has stopped (ESC neutral, speed lag 0.1 s)
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);
}

namespace {

// Output feedback's independent truth: K* for the cost CᵀQ_yC (Q_y on y = (x1, x3)) by
// model-based policy iteration, and Θ of eq. (25) from the car's model, K̃* = K*Θ.
struct OutputTruth {
  Eigen::Matrix<double, 1, 6> k_tilde;
  Eigen::MatrixXd theta;
};

OutputTruth output_truth(const DaemonConfig& c, double speed_mps) {
  const model::LateralModel m = car_model(c, speed_mps);
  Eigen::MatrixXd cm = Eigen::MatrixXd::Zero(2, 4);
  cm(0, 0) = 1.0;
  cm(1, 2) = 1.0;
  const Eigen::Matrix<double, 1, 4> k = k_star(c, speed_mps, cm.transpose() * cm);  // Q_y = I
  OutputTruth t;
  t.theta = math::state_reconstruction(m.a, m.b, cm, 2).theta;
  t.k_tilde = k * t.theta;
  return t;
}

}  // namespace

TEST_CASE(
    "output feedback: the daemon learns K~* = K* Theta from y = (x1, x3) only, then "
    "changes lane",
    "[daemon][sim][output]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.control.feedback = runtime::ControlConfig::Feedback::kOutput;
  c.storage.output_gains_path = dir.path() + "/gains-output.txt";
  REQUIRE(c.control.q_diag == Eigen::Vector4d::Ones());
  // Every tick with a full history: z holds the steering actually applied on the two previous
  // ticks and the (x1, x3) the controller measured on those ticks, re-expressed about the
  // *current* target lane's centre (exactly, also across the change of target lane); and those
  // measurements follow the simulated truth within the estimator's error.
  std::vector<double> applied, y1_origin, y3, est1_origin, est3;
  double max_u_error = 0.0, max_history_error = 0.0, max_y1_error = 0.0, max_y3_error = 0.0;
  int checked = 0, checked_across_change = 0;
  int last_target = -1;
  SimRunOptions options;
  options.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& o = d.controller().output();
    REQUIRE(o.output_feedback);
    // The simulated servo takes up the pulse when time next moves on: what it shows now is the
    // steering applied on the previous tick.
    applied.push_back(bridge.steering_rad());
    const std::size_t k = y3.size();
    const double c_now = o.lane_centre_y_m;  // model_y_left: x1 = Y − centre
    if (o.history_ready && o.engaged && k >= 2) {
      for (int i = 0; i < 2; ++i) {
        const std::size_t j = k - 1 - static_cast<std::size_t>(i);
        max_u_error = std::max(max_u_error, std::abs(o.z(i) - applied[j + 1]));
        max_history_error =
            std::max({max_history_error, std::abs(o.z(2 + 2 * i) - (est1_origin[j] - c_now)),
                      std::abs(o.z(3 + 2 * i) - est3[j])});
        max_y1_error = std::max(max_y1_error, std::abs(o.z(2 + 2 * i) - (y1_origin[j] - c_now)));
        max_y3_error = std::max(max_y3_error, std::abs(o.z(3 + 2 * i) - y3[j]));
      }
      ++checked;
      checked_across_change += last_target >= 0 && last_target != o.manoeuvre.target_lane ? 1 : 0;
    }
    last_target = o.manoeuvre.target_lane;
    Eigen::Vector4d x = Eigen::Vector4d::Zero();
    REQUIRE(bridge.true_lateral_state(0.0, &x));
    y1_origin.push_back(x(0));
    y3.push_back(x(2));
    est1_origin.push_back(o.x(0) + c_now);
    est3.push_back(o.x(2));
  };
  const SimRunResult r = sim::run_simulation(c, options);
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(checked > 300);
  REQUIRE(checked_across_change == 1);  // the tick the target lane became lane 1
  CHECK(max_u_error < 1e-9);
  CHECK(max_history_error < 1e-12);
  // The kinematic EKF lags the true lateral motion at the start of the change (measured 14 mm
  // and 11 mrad at most, 0.9 mm / 1 mrad while holding a lane).
  CHECK(max_y1_error < 0.025);
  CHECK(max_y3_error < 0.02);
  REQUIRE(r.bins.size() >= 2);
  for (int b = 0; b < 2; ++b) {
    const sim::SimBinReport& bin = r.bins[static_cast<std::size_t>(b)];
    INFO("bin " << b);
    REQUIRE(bin.learned);
    REQUIRE(bin.attempts == 1);
    REQUIRE(bin.k.cols() == 6);
    const OutputTruth t = output_truth(c, bin.speed_mps);
    // Noise-free (simulated truth) outputs with the applied steering: within 1e-6.
    const double err = (bin.k - t.k_tilde).norm() / t.k_tilde.norm();
    UNSCOPED_INFO("relative error of K~: " << err);
    CHECK(err < 1e-6);
    CHECK(bin.j_k < bin.j_k0);
  }
  REQUIRE(log_has(r, "learning in speed bin 0: ok"));
  REQUIRE(log_has(r, "K~ (on z)"));
  REQUIRE(r.change_completed);
  REQUIRE_FALSE(r.aborted);
  REQUIRE(r.final_lane == 1);
  // The state-feedback gain file is untouched; the output gains are in their own file.
  CHECK_FALSE(std::ifstream(dir.path() + "/gains.txt").good());
  REQUIRE(std::ifstream(c.storage.output_gains_path).good());
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);

  // A restart in output mode starts from the learned K~ (no exploration in those bins).
  const SimRunResult again = sim::run_simulation(c, SimRunOptions{});
  REQUIRE(log_has(again, "gains loaded from " + c.storage.output_gains_path + " (2 learned bins)"));
  REQUIRE_FALSE(log_has(again, "learning in speed bin"));
  REQUIRE(again.change_completed);
}

TEST_CASE(
    "platoon scenario: after the change the car follows the V2V leader at the spacing of "
    "eq. (39), stops behind it and drives on",
    "[daemon][sim][platoon]") {
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "platoon.yaml");
  REQUIRE(c.platoon.enabled);
  REQUIRE(c.platoon.leader_id == 3);
  const double ds = c.platoon.standstill_m, th = c.platoon.headway_s;
  // Truth: the distance between the simulated cars' reference points against eq. (39) with the
  // simulated car's true speed, d = d_s + v·t_h, and where the leader stands still (63–75 s),
  // against d_s.
  double max_cruise_error = 0.0, max_stopped_error = 0.0, max_lateral = 0.0;
  double min_distance = 1e9;
  int cruise_ticks = 0, stopped_ticks = 0;
  bool platooned_before_change_done = false;
  SimRunOptions options;
  options.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& o = d.controller().output();
    if (o.platooning && o.manoeuvre.phase != safety::Phase::kFollowLane) {
      platooned_before_change_done = true;
    }
    if (!o.platooning) {
      return;
    }
    REQUIRE(o.command.type == actuation::DrivingType::kPlatooning);
    double leader_s = 0.0, leader_v = 0.0;
    for (const sim::NeighbourState& n : bridge.neighbours()) {
      if (n.vehicle_id == 3) {
        leader_s = n.position_m;
        leader_v = n.speed_mps;
      }
    }
    const double distance = leader_s - bridge.ego_position_m();
    min_distance = std::min(min_distance, distance);
    const double t = bridge.sim_time_s();
    Eigen::Vector4d x = Eigen::Vector4d::Zero();
    REQUIRE(bridge.true_lateral_state(o.lane_centre_y_m, &x));
    if ((t > 48.0 && t < 60.0) || t > 88.0) {  // settled behind the 0.3 m/s leader
      REQUIRE(leader_v == Approx(0.3));
      max_cruise_error =
          std::max(max_cruise_error, std::abs(distance - (ds + th * bridge.true_speed_mps())));
      max_lateral = std::max(max_lateral, std::abs(x(0)));
      ++cruise_ticks;
    }
    if (t > 70.0 && t < 75.0) {  // the leader has stood still since 63 s
      REQUIRE(leader_v == 0.0);
      max_stopped_error = std::max(max_stopped_error, std::abs(distance - ds));
      CHECK(bridge.true_speed_mps() < 0.02);
      ++stopped_ticks;
    }
  };
  const SimRunResult r = sim::run_simulation(c, options);
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.change_completed);
  REQUIRE(r.bins[0].learned);
  REQUIRE_FALSE(platooned_before_change_done);
  REQUIRE(log_has(r, "platoon: following the leader"));
  REQUIRE(r.platoon_ticks > 700);
  CHECK(r.platoon_fault_ticks == 0);
  REQUIRE(r.sim.leader_messages > 800);
  REQUIRE(cruise_ticks > 150);
  REQUIRE(stopped_ticks > 50);
  // Measured: 3.2 cm (the ESC's 0.035 m/s throttle counts make the speed alternate between
  // 0.2903 and 0.3245 m/s), 0.9 cm at standstill, never closer than d_s (0.8013 m), lateral
  // 2.5 cm (the 0.44° steering count against the look-ahead loop's low gain).
  CHECK(max_cruise_error < 0.05);
  CHECK(max_stopped_error < 0.02);
  CHECK(min_distance > ds - 0.01);
  CHECK(min_distance > c.platoon.min_distance_m);
  CHECK(max_lateral < 0.05);
  CHECK(r.platoon_final_speed_mps == Approx(0.3).margin(0.04));  // drove on after the stop
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);
}

TEST_CASE("platoon scenario with a stale leader: the car brakes to a stop and keeps its lane",
          "[daemon][sim][platoon]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "platoon.yaml");
  // The leader broadcasts at sim.neighbour_rate_hz (10 Hz): with a 1 ms age limit nearly every
  // tick sees a stale leader, as if V2V had failed the moment platooning started.
  c.platoon.leader_max_age_us = 1000;
  double max_lateral = 0.0, min_distance = 1e9;
  double speed_at_start = -1.0;
  SimRunOptions options;
  options.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& o = d.controller().output();
    if (!o.platooning) {
      return;
    }
    if (speed_at_start < 0.0) {
      speed_at_start = bridge.true_speed_mps();
    }
    Eigen::Vector4d x = Eigen::Vector4d::Zero();
    REQUIRE(bridge.true_lateral_state(o.lane_centre_y_m, &x));
    max_lateral = std::max(max_lateral, std::abs(x(0)));
    for (const sim::NeighbourState& n : bridge.neighbours()) {
      if (n.vehicle_id == 3) {
        min_distance = std::min(min_distance, n.position_m - bridge.ego_position_m());
      }
    }
  };
  const SimRunResult r = sim::run_simulation(c, options);
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.change_completed);
  REQUIRE(r.platoon_ticks > 100);
  REQUIRE(r.platoon_fault_ticks > r.platoon_ticks / 2);
  REQUIRE(log_has(r, "platoon: FAULT leader message too old: braking"));
  CHECK(speed_at_start > 0.25);
  CHECK(r.platoon_final_speed_mps < 0.02);  // braked to a stop at max_decel_mps2
  CHECK(min_distance > c.platoon.standstill_m);
  CHECK(max_lateral < 0.05);  // −K·x kept the lane while the follower's steering was unusable
  require_neutral(c, r.final_steering_pulse_us, r.final_throttle_pulse_us);
}

TEST_CASE("orphan temp files of an interrupted save are removed at start and logged",
          "[daemon][sim][gains]") {
  test::TempDir dir;
  const std::string gains = dir.path() + "/gains.txt";
  const std::string orphan = dir.path() + "/gains.txt.tmp.Ab3dE9";  // as mkstemp names them
  const std::string unrelated = dir.path() + "/gains.txt.tmp.notours";
  std::ofstream(orphan) << "adpilot-gains\nversion=1\n";  // a save killed half way
  std::ofstream(unrelated) << "x";
  const DaemonConfig c = sim_config(gains, "learn_and_change.yaml");
  SimRunOptions o;
  o.max_ticks = 3;
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(log_has(r, "removed 1 temporary file of " + gains +
                         " left by an interrupted save: gains.txt.tmp.Ab3dE9"));
  CHECK(access(orphan.c_str(), F_OK) != 0);
  CHECK(access(unrelated.c_str(), F_OK) == 0);
}

namespace {
// The simulator's bridge seen through a host whose wall clock (the clock inbound senders stamp
// with, Bridge::wall_us) steps by step_us once armed; the loop's own timeline does not.
class SteppedWallClock final : public runtime::Bridge {
 public:
  explicit SteppedWallClock(sim::SimBridge& sim) : sim_(sim) {}
  runtime::MonotonicClock& clock() override { return sim_.clock(); }
  std::int64_t epoch_us(std::int64_t ns) const override { return sim_.epoch_us(ns); }
  std::int64_t wall_us(std::int64_t ns) const override { return sim_.epoch_us(ns) + step_us; }
  hal::ByteStream& serial() override { return sim_.serial(); }
  hal::I2cBus& i2c() override { return sim_.i2c(); }
  std::int64_t step_us = 0;

 private:
  sim::SimBridge& sim_;
};
}  // namespace

TEST_CASE("after a +-60 s host clock step operator commands are still honoured",
          "[daemon][sim][lcm][clock]") {
  // Host clock step: with the wall-clock offset frozen at start every command after the step
  // was refused as stale / future, STOP included.
  const std::int64_t step = GENERATE(std::int64_t{60'000'000}, std::int64_t{-60'000'000});
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.sim->requests.clear();
  c.schedule.clear();
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  telemetry::Telemetry telemetry(c.telemetry, lcm);
  REQUIRE(telemetry.start());
  sim::SimBridge sim(c, &lcm, sim::inbound_handled(telemetry));
  SteppedWallClock host(sim);
  runtime::Daemon daemon(c, host, &telemetry, nullptr);
  const std::string channel = c.telemetry.inputs[telemetry::index(telemetry::Input::kCommand)];
  auto send = [&](std::int8_t command, std::int64_t seq) {
    adpilot::operator_command_t m{};
    m.utime = host.wall_us(sim.now_ns());  // a sender on the (stepped) host clock
    m.seq = seq;
    m.target_vehicle_id = c.telemetry.limits.own_vehicle_id;
    m.command = command;
    lcm.publish(channel, &m);
  };
  std::uint64_t sent_left = 0, sent_stop = 0, stopped = 0;
  daemon.set_tick_observer([&](const runtime::Daemon& d) {
    const std::uint64_t t = d.counters().ticks;
    const control::ControllerOutput& o = d.controller().output();
    if (sent_left == 0 && d.controller().learning_settled() && o.engaged) {
      host.step_us = step;  // the step, then a lane change request on the new clock
      send(adpilot::operator_command_t::COMMAND_LANE_CHANGE_LEFT, 1);
      sent_left = t;
    }
    if (sent_left != 0 && sent_stop == 0 && t == sent_left + 12) {
      send(adpilot::operator_command_t::COMMAND_STOP, 2);
      sent_stop = t;
    }
    if (sent_stop != 0 && stopped == 0 && !o.engaged) {
      stopped = t;
    }
  });
  runtime::DaemonOptions o;
  o.finished = &sim.finished();
  o.state_reference = &sim;
  o.max_ticks = 320;
  o.log = [](const std::string&) {};
  const runtime::DaemonResult r = daemon.run(o);
  telemetry.stop();
  REQUIRE(r.exit_code == 0);
  REQUIRE(sent_stop > sent_left);
  CHECK(daemon.counters().commands == 2);  // both accepted
  CHECK(telemetry.inbound().stats(telemetry::Input::kCommand).rejected_total() == 0);
  CHECK(stopped > sent_stop);
  CHECK_FALSE(daemon.controller().output().engaged);
}

TEST_CASE("the daemon's log callback is never entered by two threads at once", "[daemon][sim]") {
  // The loop, the logger thread and the gain saver all log; the callback is the caller's (here
  // and in run_simulation it appends to a vector), so the daemon must serialise the calls. With
  // a callback that takes its time, the learning event (logger) and "gains saved" (saver) of the
  // same tick overlap unless the daemon serialises them (found by ASan as a heap-use-after-free
  // in run_simulation's vector).
  test::TempDir dir;
  const DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  std::atomic<int> inside{0};
  std::atomic<int> most_inside{0};
  std::atomic<int> lines{0};
  SimRunOptions o;
  o.log = [&](const std::string&) {
    const int now = ++inside;
    int seen = most_inside.load();
    while (now > seen && !most_inside.compare_exchange_weak(seen, now)) {
    }
    // Busy for 20 ms: the logger thread is inside the callback for much of the run, so a line of
    // the saver or the loop lands in that window unless the daemon serialises the calls.
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(20);
    while (std::chrono::steady_clock::now() < until) {
    }
    ++lines;
    --inside;
  };
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.counters.gains_saved >= 1);  // the saver thread logged too
  CHECK(lines.load() == static_cast<int>(r.log.size()));
  CHECK(most_inside.load() == 1);
}

TEST_CASE("from ±2 cm fixes the daemon learns K* of the car from its raw window, and keeps it",
          "[daemon][sim][learning]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  SimRunOptions o;
  o.max_ticks = 170;  // one attempt in bin 0 (100 samples after 2 s of settling), its trial
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.counters.windows_written == 1);
  REQUIRE(r.counters.window_write_failures == 0);
  REQUIRE(r.counters.windows_dropped == 0);
  const std::string windows = dir.path() + "/windows";
  REQUIRE(runtime::windows_dir(c) == windows);
  std::vector<std::string> files;
  for (const std::string& name : test::TempDir::list(windows)) {
    files.push_back(windows + "/" + name);
  }
  REQUIRE(files.size() == 1);
  const ident::RawWindow w = runtime::read_raw_window_file(files[0]);
  REQUIRE(w.find("speed_bin") != nullptr);
  CHECK(*w.find("speed_bin") == "0");
  CHECK(*w.find("attempt") == "1");
  CHECK(*w.find("dropped_samples") == "0");
  REQUIRE(w.find("learning") != nullptr);
  CHECK(*w.find("learning") == "accepted");  // the helper's verdict on this very window
  // One u and one v per collecting tick (the 100 transitions need 101 ticks), the fixes at the
  // simulated 16 Hz and the gyro at 100 Hz over the same span.
  REQUIRE(*w.find("ticks") == std::to_string(w.u.size()));
  CHECK(w.u.size() == 101);
  CHECK(w.v.size() == w.u.size());
  const double span = w.u.back().t - w.u.front().t;
  CHECK(span == Approx(100 * c.control.sample_time_s).margin(1e-3));
  CHECK(std::abs(static_cast<double>(w.y.size()) - span * c.sim->position_rate_hz) <= 2.0);
  CHECK(std::abs(static_cast<double>(w.r.size()) - span * c.sim->imu_rate_hz) <= 2.0);
  // Independent truth: the output-error identification and Algorithm 2 on the smoothed states
  // of this window (adpilot learn --raw) against K* of the simulated car by Algorithm 1. The
  // learning issue's bar from 100 samples at ±2 cm is a median of 1 % and a maximum of 5 %.
  const ident::WindowLearningResult learned =
      ident::learn_from_window(w, runtime::window_learning_config(c, &w));
  INFO(learned.message);
  REQUIRE(learned.ok());
  double speed = 0.0;
  for (const ident::TimedValue& v : w.v) {
    speed += v.value / static_cast<double>(w.v.size());
  }
  const Eigen::Matrix<double, 1, 4> ks = k_star(c, speed);
  const double error = (learned.k - ks).norm() / ks.norm();
  INFO("K = " << learned.k << ", K* = " << ks << ", error " << error);
  CHECK(error < 0.05);
  // The daemon ran the same computation on its helper thread and installed that gain
  // (control.learn_from: window): bit for bit the offline result, first attempt.
  REQUIRE(c.control.learn_from == runtime::ControlConfig::LearnFrom::kWindow);
  REQUIRE(r.bins[0].learned);
  CHECK(r.bins[0].attempts == 1);
  CHECK((r.bins[0].k - learned.k).norm() == 0.0);
  CHECK(log_has(r, "window learning in speed bin 0 (attempt 1): accepted"));
  // ... and saved it: the next run starts with it.
  runtime::GainStore store(c.storage.gains_path, c.control.speed_bin_edges_mps,
                           std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4));
  REQUIRE(store.load().status == runtime::GainLoadResult::Status::kLoaded);
  REQUIRE(store.is_learned(0));
  for (int i = 0; i < 4; ++i) {
    CHECK(store.gain_for_bin(0)[static_cast<std::size_t>(i)] == learned.k(i));
  }
}

TEST_CASE("fix-synchronous ticks compute from a fresh fix, learn K* and keep the lane as well",
          "[daemon][sim][learning][sync]") {
  // The same run (±2 cm fixes, learning bin 0 from its raw window, its trial) on the grid and
  // with runtime.tick_sync: fix. Independent truth: the simulated car's state and K* of its
  // model (Algorithm 1), and the stream's own schedule (16 Hz) for the tick times.
  struct Run {
    SimRunResult r;
    std::vector<double> wake_s;  // tick times (simulated)
    std::size_t placed = 0, ticks_after_lock = 0;
    double max_age_placed_ms = 0.0;
    std::string window;
  };
  const auto run = [](bool fix) {
    test::TempDir dir;
    DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
    on_car_sensors(c);
    c.runtime.tick_sync =
        fix ? runtime::RuntimeConfig::TickSync::kFix : runtime::RuntimeConfig::TickSync::kGrid;
    Run out;
    SimRunOptions o;
    o.max_ticks = 180;
    o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& b) {
      out.wake_s.push_back(b.sim_time_s());
      if (d.fix_sync() != nullptr && d.fix_sync()->placed()) {
        ++out.placed;
        out.max_age_placed_ms =
            std::max(out.max_age_placed_ms,
                     static_cast<double>(d.controller().output().pose.fix_age_us) / 1e3);
      }
      out.ticks_after_lock += d.fix_sync() != nullptr && out.placed > 0 ? 1 : 0;
    };
    out.r = sim::run_simulation(c, o);
    const std::vector<std::string> files = test::TempDir::list(dir.path() + "/windows");
    REQUIRE(files.size() == 1);
    out.window = test::read_file(dir.path() + "/windows/" + files[0]);
    return out;
  };
  const Run grid = run(false);
  const Run fix = run(true);
  for (const Run* r : {&grid, &fix}) {
    INFO(sim::format_summary(r->r));
    REQUIRE(r->r.daemon.exit_code == 0);
    REQUIRE(r->r.bins[0].learned);
    const double error = r->r.bins[0].relative_error;  // |K - K*| / |K*| at the learned speed
    CHECK(error < 0.02);
  }
  CHECK(grid.placed == 0);
  // Placed from the second half-second on, every tick after that; each computes from a fix at
  // most 2 ms old (the device's whole-millisecond stamps), against up to a fix period on the grid.
  CHECK(fix.placed + 8 >= fix.wake_s.size());
  CHECK(fix.placed == fix.ticks_after_lock);
  CHECK(fix.max_age_placed_ms <= 2.0);
  CHECK(grid.r.fix_age_mean_ms > 10.0 * fix.r.fix_age_mean_ms);
  // The ticks are one or two fix periods apart and keep the loop's mean rate 1/t_s.
  for (std::size_t i = 20; i + 1 < fix.wake_s.size(); ++i) {
    const double dt = fix.wake_s[i + 1] - fix.wake_s[i];
    INFO("tick " << i << ": " << dt << " s");
    CHECK((std::abs(dt - 0.0625) < 2e-3 || std::abs(dt - 0.125) < 2e-3));
  }
  const double span = fix.wake_s.back() - fix.wake_s[20];
  CHECK(span / static_cast<double>(fix.wake_s.size() - 21) == Approx(0.083).epsilon(0.03));
  // The window holds the real tick times; its learning resampled it.
  const ident::RawWindow w = ident::parse_raw_window(fix.window, "fix-window.csv");
  DaemonConfig c = sim_config("unused", "learn_and_change.yaml");
  on_car_sensors(c);
  const ident::WindowLearningResult learned =
      ident::learn_from_window(w, runtime::window_learning_config(c, &w));
  REQUIRE(learned.ok());
  CHECK(learned.resampled);
  CHECK((learned.k - fix.r.bins[0].k).norm() == 0.0);  // what the daemon's helper computed
}

TEST_CASE("lane keeping with K* under +-2 cm fixes: fix-synchronous ticks against the grid",
          "[daemon][sim][sync]") {
  // No learning, no exploration: K* of the car drives from 5 cm off the centre line for 30 s,
  // with the car's sensor noise (seeded). The truth is the simulated car's x1.
  const auto rms = [](bool fix) {
    test::TempDir dir;
    DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
    on_car_sensors(c);
    c.control.learn = false;
    c.schedule.clear();
    c.sim->requests.clear();
    c.control.k0 = k_star(c, c.control.cruise_speed_mps);
    c.sim->initial_x1_m = 0.05;
    c.runtime.tick_sync =
        fix ? runtime::RuntimeConfig::TickSync::kFix : runtime::RuntimeConfig::TickSync::kGrid;
    SimRunOptions o;
    o.max_ticks = 360;
    double sum = 0.0;
    int n = 0;
    o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& b) {
      Eigen::Vector4d x;
      b.true_lateral_state(d.controller().output().lane_centre_y_m, &x);
      if (b.sim_time_s() > 5.0) {  // after the start and the first correction
        sum += x(0) * x(0);
        ++n;
      }
    };
    const SimRunResult r = sim::run_simulation(c, o);
    REQUIRE(r.daemon.exit_code == 0);
    REQUIRE(n > 250);
    return std::sqrt(sum / n);
  };
  const double grid = rms(false), fix = rms(true);
  INFO("RMS x1 (true) grid " << grid << " m, fix-synchronous " << fix << " m");
  CHECK(grid < 0.02);  // below the fixes' own σ: the filter and the loop average it
  CHECK(fix < 0.02);
  CHECK(fix < 1.25 * grid);
}

TEST_CASE("once bin 0 is identified its observer gives x2 and x4 closer to the car's truth",
          "[daemon][sim][learning][observer]") {
  // Learning issue, item 5: from the gate's verdict on, x2 and x4 come from the observer on the
  // identified model. The truth is the simulated car's own lateral state (its side slip
  // included), which the daemon never sees; the peer is the kinematic x2 = v·sin ψ of the same
  // tick.
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  SimRunOptions o;
  o.max_ticks = 300;  // learning at tick ~142, the trial, then the lane change in bin 0
  int before = 0, after = 0;
  double observer_x2 = 0.0, kinematic_x2 = 0.0, observer_x4 = 0.0, kinematic_x4 = 0.0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& out = d.controller().output();
    if (!out.lateral_valid) {
      return;
    }
    if (!out.observer_active) {
      ++before;
      return;
    }
    ++after;
    Eigen::Vector4d truth;
    bridge.true_lateral_state(out.lane_centre_y_m, &truth);
    observer_x2 += std::pow(out.x(1) - truth(1), 2);
    kinematic_x2 += std::pow(out.x_kinematic(1) - truth(1), 2);
    observer_x4 += std::pow(out.x(3) - truth(3), 2);
    kinematic_x4 += std::pow(out.x_kinematic(3) - truth(3), 2);
    // x1 and x3 stay the pose filter's.
    CHECK(out.x(0) == out.x_kinematic(0));
    CHECK(out.x(2) == out.x_kinematic(2));
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.bins[0].learned);
  REQUIRE(before > 100);  // K0's ticks and the learning window: the kinematic x
  REQUIRE(after > 100);   // the trial and the change: the observer's
  const double n = after;
  INFO("x2 RMS error: observer " << std::sqrt(observer_x2 / n) << " m/s, kinematic "
                                 << std::sqrt(kinematic_x2 / n) << " m/s; x4: observer "
                                 << std::sqrt(observer_x4 / n) << ", filter "
                                 << std::sqrt(kinematic_x4 / n) << " rad/s over " << after
                                 << " ticks");
  CHECK(observer_x2 < 0.5 * kinematic_x2);
  CHECK(observer_x4 <= kinematic_x4);
}

TEST_CASE("behind a steering servo the observer with the servo's model beats the kinematic x2",
          "[daemon][sim][learning][observer]") {
  // The simulated car's road wheel lags the command (τ = 0.05 s) and the configuration says so
  // (control.servo_time_constant_s, a bench measurement): the window's model has the servo, and
  // from the gate's verdict on the observer runs on z = (x, δ). Truth: the simulated car's state.
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  c.sim->effects.servo_time_constant_s = 0.05;
  c.identification.servo_time_constant_s = 0.05;
  SimRunOptions o;
  o.max_ticks = 300;
  int after = 0;
  double observer_x2 = 0.0, kinematic_x2 = 0.0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& out = d.controller().output();
    if (!out.lateral_valid || !out.observer_active) {
      return;
    }
    ++after;
    Eigen::Vector4d truth;
    bridge.true_lateral_state(out.lane_centre_y_m, &truth);
    observer_x2 += std::pow(out.x(1) - truth(1), 2);
    kinematic_x2 += std::pow(out.x_kinematic(1) - truth(1), 2);
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.bins[0].learned);
  CHECK(log_has(r, "gain spread"));  // the servo's model was used
  REQUIRE(after > 100);
  INFO("x2 RMS error: observer " << std::sqrt(observer_x2 / after) << " m/s, kinematic "
                                 << std::sqrt(kinematic_x2 / after) << " m/s over " << after
                                 << " ticks");
  CHECK(observer_x2 < 0.5 * kinematic_x2);
}

TEST_CASE("after a restart a loaded gain gets its identified model back from its window",
          "[daemon][sim][learning][observer]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  SimRunOptions first;
  first.max_ticks = 170;  // bin 0 learns from its window and passes its trial
  const SimRunResult r1 = sim::run_simulation(c, first);
  REQUIRE(r1.bins[0].learned);
  // The same car again: the gain comes from the file, its model from the window that gave it,
  // and the observer drives from the first steady ticks (no learning in this run).
  SimRunOptions second;
  second.max_ticks = 80;
  int observed = 0;
  second.on_tick = [&](const runtime::Daemon& d, sim::SimBridge&) {
    observed += d.controller().output().observer_active ? 1 : 0;
  };
  const SimRunResult r2 = sim::run_simulation(c, second);
  INFO(sim::format_summary(r2));
  CHECK(log_has(r2, "speed bin 0: identified model restored from window-"));
  CHECK(observed > 30);  // engaged at tick 14, steady 2 s later, then every tick
  // A window of another gain never gives its model: with the window gone (or, the same, a
  // different gain in the file) the bin drives with the kinematic x2 and says so.
  for (const std::string& name : test::TempDir::list(dir.path() + "/windows")) {
    REQUIRE(std::remove((dir.path() + "/windows/" + name).c_str()) == 0);
  }
  observed = 0;
  const SimRunResult r3 = sim::run_simulation(c, second);
  CHECK(log_has(r3, "speed bin 0: no window of its learned gain in"));
  CHECK(observed == 0);
}

TEST_CASE("a standing car keeps its heading and pulls away to learn (seed 10 of the study)",
          "[daemon][sim][learning][estimator]") {
  // Found by `adpilot study learning`: with seed 10's noise and a heading prior of ±0.5 rad the
  // pose filter turned the noise of a standing car's fixes into a speed and, through it, a
  // heading of 56 degrees before the car engaged (ψ is unobservable at v = 0); the controller
  // steered hard to correct it, the car left its lane and disengaged, and bin 0 never
  // collected. The car is set down along its lane: the prior is ±0.1 rad (estimator.
  // initial_heading_std_rad), and the heading stays within it.
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  c.sim->seed = 10;
  SimRunOptions o;
  o.max_ticks = 170;
  double worst_standing = 0.0, worst_driving = 0.0;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge& bridge) {
    const control::ControllerOutput& out = d.controller().output();
    if (!out.pose.initialised) {
      return;
    }
    Eigen::Vector4d truth;
    bridge.true_lateral_state(out.lane_centre_y_m, &truth);
    const double error = std::abs(out.x(2) - truth(2));  // x3: the heading
    double& worst = bridge.true_speed_mps() < 1e-3 ? worst_standing : worst_driving;
    worst = std::max(worst, error);
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  INFO("heading error: standing " << worst_standing << " rad, driving " << worst_driving);
  CHECK(worst_standing < 0.1);
  CHECK(worst_driving < 0.1);
  CHECK_FALSE(log_has(r, "disengaged"));
  CHECK(r.bins[0].learned);
}

TEST_CASE("with output feedback the window gives K~ = K Theta of the identified model",
          "[daemon][sim][learning]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  c.control.feedback = runtime::ControlConfig::Feedback::kOutput;
  c.storage.output_gains_path = dir.path() + "/gains-output.txt";
  SimRunOptions o;
  o.max_ticks = 170;  // learning at tick ~142, then the 1.5 s trial
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.bins.size() >= 1);
  const sim::SimBinReport& b0 = r.bins[0];
  REQUIRE(b0.learned);
  REQUIRE(b0.k.cols() == 6);
  // K̃* = K*·Θ for output feedback's cost yᵀQ_y y (the summary's truth, from the simulated car).
  const double error = (b0.k - b0.k_star).norm() / b0.k_star.norm();
  INFO("K~ = " << b0.k << ", K~* = " << b0.k_star << ", error " << error);
  CHECK(error < 0.05);
  CHECK(b0.j_k < b0.j_k0);
}

TEST_CASE("a window that cannot be written is reported and counted, and the run goes on",
          "[daemon][sim][learning]") {
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  c.storage.windows_dir = dir.write("not-a-directory", "x") + "/windows";
  SimRunOptions o;
  o.max_ticks = 170;  // learning at tick ~142, then the 1.5 s trial
  const SimRunResult r = sim::run_simulation(c, o);
  REQUIRE(r.daemon.exit_code == 0);
  CHECK(r.counters.windows_written == 0);
  CHECK(r.counters.window_write_failures == 1);
  CHECK(log_has(r, "learning window NOT written: cannot create " + c.storage.windows_dir));
  CHECK(r.bins[0].learned);  // learning itself is unaffected (truth states here)
}

TEST_CASE("a gain that breaches its guarded trial is dropped, published and never saved",
          "[daemon][sim][learning][trial]") {
  test::TempDir dir;
  const std::string gains = dir.path() + "/gains.txt";
  DaemonConfig c = sim_config(gains, "learn_and_change.yaml");
  // K* itself (learned from the true state) against an envelope tighter than the millimetres the
  // exploration leaves behind at the start of the trial, starting at once (wait_s = 0): the
  // trial breaches on the offset.
  c.control.trial.max_offset_m = 1e-4;
  c.control.trial.wait_s = 0.0;
  SimRunOptions o;
  std::int8_t last_result = -1;
  std::int8_t phase_during_trial = -1;
  o.on_tick = [&](const runtime::Daemon& d, sim::SimBridge&) {
    const control::ControllerOutput& out = d.controller().output();
    if (out.trial_started) {
      phase_during_trial = d.last_adp().phase;
    }
    last_result = d.last_adp().result;
  };
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  REQUIRE(r.daemon.exit_code == 0);
  REQUIRE(r.bins.size() >= 1);
  CHECK_FALSE(r.bins[0].learned);
  // Three attempts, each K* and each breaching: the scheduled change waits for the bin's final
  // verdict (2 s after the third breach).
  CHECK(r.bins[0].attempts == 3);
  CHECK(log_has(r, "learning in speed bin 0: ok, 12 iterations, K = [0.753518"));
  CHECK(log_has(r, "on trial (on trial: drives lane keeping under watch)"));
  CHECK(log_has(r, "REVERTED to the previous gain (trial breached (lateral offset): |x1| "));
  CHECK_FALSE(log_has(r, "gains saved"));
  CHECK(phase_during_trial == adpilot::adp_status_t::PHASE_VALIDATING);
  CHECK(last_result == adpilot::adp_status_t::RESULT_TRIAL_BREACH);
  std::ifstream file(gains);
  CHECK_FALSE(file.good());  // nothing was ever accepted: no gain file
}

TEST_CASE("a run of gated fixes never lets the position go stale: the gate gives up first",
          "[daemon][sim][estimation]") {
  // Found by adpilot study learning: with ±2 cm fixes (sim.seed 10) the innovation gate refused
  // five fixes in a row as the car pulled away; at 16 Hz that is 312 ms without an accepted fix,
  // beyond safety.position_stale_us (300 ms), so the car stopped with FAULT position stale
  // before the gate's re-initialisation after max_consecutive_gated could happen.
  test::TempDir dir;
  DaemonConfig c = sim_config(dir.path() + "/gains.txt", "learn_and_change.yaml");
  on_car_sensors(c);
  c.sim->seed = 10;
  SimRunOptions o;
  o.max_ticks = 60;  // engaged at tick 14, the fault came at tick 23
  const SimRunResult r = sim::run_simulation(c, o);
  INFO(sim::format_summary(r));
  CHECK(r.daemon.exit_code == 0);
  CHECK_FALSE(log_has(r, "FAULT position stale"));
  CHECK(r.daemon.ticks == 60);
}
