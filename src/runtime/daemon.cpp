// adpilotd's loop: inputs → controller → outputs and telemetry (see daemon.hpp): set-up, the
// gain-saver thread and the loop. The per-tick I/O is the input stage (input_stage.cpp) and the
// output stage (output_stage.cpp), the telemetry daemon_telemetry.cpp, the event log
// daemon_events.cpp.
#include "adpilot/runtime/daemon.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::runtime {

namespace {

std::vector<double> store_k0(const DaemonConfig& c) {
  if (c.control.feedback == ControlConfig::Feedback::kOutput) {
    const std::vector<double>& e = c.control.speed_bin_edges_mps;
    int bin = 0;
    while (static_cast<std::size_t>(bin) + 2 < e.size() &&
           c.control.cruise_speed_mps >= e[static_cast<std::size_t>(bin) + 1]) {
      ++bin;
    }
    const auto k = output_feedback_k0(c, bin);
    return std::vector<double>(k.data(), k.data() + k.size());
  }
  return std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4);
}

}  // namespace

// --- set-up ---------------------------------------------------------------------------------

Daemon::Daemon(const DaemonConfig& config, Bridge& bridge, telemetry::Telemetry* telemetry,
               ServiceNotifier* notifier)
    : config_(config),
      bridge_(bridge),
      telemetry_(telemetry),
      notifier_(notifier != nullptr ? notifier : &null_notifier_),
      store_(active_gains_path(config), config.control.speed_bin_edges_mps, store_k0(config)),
      input_(config, bridge, telemetry),
      output_(config, bridge.i2c()),
      timer_(bridge.clock(),
             static_cast<std::int64_t>(std::llround(config.control.sample_time_s * 1e9))),
      tick_sync_(config.runtime.tick_sync == RuntimeConfig::TickSync::kFix),
      fix_sync_(static_cast<std::int64_t>(std::llround(config.runtime.tick_margin_s * 1e6)),
                bridge.serial_waits()),
      window_mailbox_(control::WindowRecorder::for_window(config.control.learning_samples,
                                                          config.control.sample_time_s)),
      window_scratch_(window_mailbox_),
      windows_dir_(windows_dir(config)) {
  if (const char* uniform = uniform_ticks_required_by(config); tick_sync_ && uniform != nullptr) {
    throw std::invalid_argument(std::string("runtime.tick_sync: fix needs state feedback learning "
                                            "from raw windows, not ") +
                                uniform + "; set runtime.tick_sync: grid");
  }
  gain_cleanup_ = store_.remove_orphan_temp_files().message;  // before the saver thread starts
  gain_load_ = store_.load();
  controller_ = std::make_unique<control::Controller>(control_config(config_), store_.schedule());
  restore_bin_models();
}

DaemonCounters Daemon::counters() const noexcept {
  DaemonCounters c = counters_;
  const InputCounters& in = input_.counters();
  c.serial_bytes = in.serial_bytes;
  c.serial_errors = in.serial_errors;
  c.fixes = in.fixes;
  c.imu_samples = in.imu_samples;
  c.neighbour_messages = in.neighbour_messages;
  c.commands = in.commands;
  c.depth_messages = in.depth_messages;
  c.leader_messages = in.leader_messages;
  c.pwm_writes = output_.counters().pwm_writes;
  c.pwm_write_failures = output_.counters().pwm_write_failures;
  c.gains_saved = saver_counters_.gains_saved.load(std::memory_order_relaxed);
  c.gain_save_failures = saver_counters_.gain_save_failures.load(std::memory_order_relaxed);
  c.windows_written = saver_counters_.windows_written.load(std::memory_order_relaxed);
  c.window_write_failures = saver_counters_.window_write_failures.load(std::memory_order_relaxed);
  return c;
}

Daemon::~Daemon() {
  stop_threads();
}

void Daemon::stop_threads() {
  threads_stop_.store(true);
  wake_.notify_all();
  if (logger_.joinable()) {
    logger_.join();
  }
  if (saver_.joinable()) {
    saver_.join();
  }
}

// --- helper threads --------------------------------------------------------------------------
void Daemon::saver_main() {
  for (;;) {
    const bool stopping = threads_stop_.load();
    bool took = false;
    {
      std::lock_guard<std::mutex> lock(handed_mutex_);
      for (std::size_t bin = 0; bin < handed_.size(); ++bin) {
        if (handed_[bin].full) {
          store_.set_learned(bin, handed_[bin].k.data(), store_.gain_size());
          handed_[bin].full = false;
          took = true;
        }
      }
    }
    if (took) {
      const std::string error = store_.save();
      if (error.empty()) {
        ++saver_counters_.gains_saved;
        emit("gains saved to " + store_.path());
      } else {
        ++saver_counters_.gain_save_failures;
        emit("gain save FAILED (the previous file is intact): " + error);
      }
      continue;  // look at the hand-over again before sleeping
    }
    if (write_pending_window()) {
      continue;
    }
    if (stopping) {
      return;
    }
    std::unique_lock<std::mutex> lock(wake_mutex_);
    wake_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

// --- the loop --------------------------------------------------------------------------------

void Daemon::emit(const std::string& line) {
  const std::lock_guard<std::mutex> lock(log_mutex_);
  log_(line);
}

void Daemon::log_gain_load() {
  if (!gain_cleanup_.empty()) {
    emit(gain_cleanup_);
  }
  if (gain_load_.status == GainLoadResult::Status::kLoaded) {
    emit("gains loaded from " + store_.path() + " (" + std::to_string(gain_load_.learned_bins) +
         " learned bins)");
    for (const std::string& line : model_restore_log_) {
      emit(line);
    }
  } else if (gain_load_.status == GainLoadResult::Status::kRejected) {
    emit("gain file IGNORED, using K0: " + gain_load_.message);
  } else {
    emit("no gain file yet (" + store_.path() +
         "): " + (controller_->output_feedback() ? "K~0" : "K0") + " in every speed bin");
  }
}

// PCA9685 bring-up with outputs off, then neutral before anything else. False (and the reason
// in `result`) when the chip does not come up in time.
bool Daemon::bring_up_pwm(const DaemonOptions& options, DaemonResult& result) {
  if (!output_.bring_up(bridge_.clock(), options.pwm_bring_up_timeout_us, &result.reason)) {
    result.exit_code = 1;
    emit(result.reason);
    return false;
  }
  DaemonEvent e;
  e.kind = DaemonEvent::Kind::kPwmReady;
  e.prescale = output_.chip().prescale();
  e.frequency_hz = output_.chip().achieved_frequency_hz();
  log_event(e);
  e.kind = DaemonEvent::Kind::kStarted;
  e.lane = config_.lane.start_lane;
  log_event(e);
  return true;
}

// The fixes and gyro samples decoded this tick reach the filter in the order they arrived; those
// decoded while the fix-synchronous tick waited for its fix went in then (EarlySink), so the tick
// itself applies the fix and what came with it.
void Daemon::feed_estimator(const Inputs& in) noexcept {
  for (std::size_t i = in.early_count; i < in.sample_count; ++i) {
    feed(in.samples[i]);
  }
}

// Every position frame's time goes to the tick placement.
void Daemon::feed(const InputSample& sample) noexcept {
  if (sample.kind == InputSample::Kind::kFix) {
    fix_sync_.add_fix(sample.fix.utime_us, sample.fix_latency_us);
    controller_->add_fix(sample.fix);
  } else {
    controller_->add_imu(sample.imu);
  }
}

// The time since the previous tick: t_s on the grid; with fix-synchronous ticks the real
// interval (P or 2P of the fix period), within [t_s/4, 4·t_s].
double Daemon::tick_interval_s(std::int64_t now_us) noexcept {
  const double ts = config_.control.sample_time_s;
  const std::int64_t previous = previous_tick_us_;
  previous_tick_us_ = now_us;
  if (!tick_sync_ || previous < 0) {
    return ts;
  }
  return std::clamp(static_cast<double>(now_us - previous) * 1e-6, 0.25 * ts, 4.0 * ts);
}

// The faults the shell sees: the serial link, the PCA9685, the loop's overruns.
std::uint32_t Daemon::shell_faults(const ReadStatus& read, const Tick& tick) const noexcept {
  std::uint32_t faults = 0;
  if (read.serial_down) {
    faults |= control::fault::kSerial;
  }
  if (output_.faulted()) {
    faults |= control::fault::kI2c;
  }
  if (tick.overrun_streak >= static_cast<std::uint32_t>(config_.safety.overrun_streak_limit)) {
    faults |= control::fault::kOverrunStreak;
  }
  return faults;
}

// After the PCA9685 write: the steering the chip really emits (the output stage's, after the
// 12-bit quantisation) back to the controller, and an accepted gain handed to the saver thread
// without ever blocking the loop.
void Daemon::after_write(const control::ControllerOutput& o, const WriteStatus& written) noexcept {
  if (written.ok) {
    controller_->set_applied_steering(written.applied_steering_rad);
  }
  if (o.gain_accepted) {
    unsent_bins_ |= 1u << static_cast<unsigned>(o.learned_bin);
  }
  if (o.window_ready) {
    hand_over_window(o);
  }
  if (unsent_bins_ != 0) {
    hand_over_gains();
  }
}

// Copies every accepted, not yet handed-over bin's gain from the controller's schedule for the
// saver thread. Never blocks: when the saver holds the lock, the bins wait for a later tick.
void Daemon::hand_over_gains() noexcept {
  if (!handed_mutex_.try_lock()) {
    return;
  }
  for (std::size_t bin = 0; bin < handed_.size(); ++bin) {
    if ((unsent_bins_ & (1u << bin)) != 0) {
      const std::vector<double>& k = controller_->gains().gain_for_bin(bin);
      std::copy(k.begin(), k.end(), handed_[bin].k.begin());
      handed_[bin].full = true;
    }
  }
  unsent_bins_ = 0;
  handed_mutex_.unlock();
  wake_.notify_one();
}

// Neutral first, whatever the reason; then the helper threads stop and the gains accepted in
// the last ticks that the saver thread had not taken yet are saved.
void Daemon::shut_down(const DaemonOptions& options, int exit_code, const char* reason) {
  MonotonicClock& clock = bridge_.clock();
  const double dt_s = config_.control.sample_time_s;
  notifier_->stopping();
  for (int i = 0; i < options.neutral_ticks_on_exit; ++i) {
    const actuation::ActuatorOutput& n = controller_->hold_neutral(dt_s);
    output_.step(clock.now_ns() / 1000);
    output_.write(n);
    if (i + 1 < options.neutral_ticks_on_exit) {
      clock.sleep_until_ns(clock.now_ns() + static_cast<std::int64_t>(dt_s * 1e9));
    }
  }
  DaemonEvent e;
  e.kind = DaemonEvent::Kind::kStopping;
  e.tick = counters_.ticks;
  e.exit_code = exit_code;
  e.text = reason;
  log_event(e);
  stop_threads();
  // The saver has saved everything it was handed; what the loop could not hand over yet is
  // saved here, from the controller's schedule.
  if (unsent_bins_ != 0) {
    for (std::size_t bin = 0; bin < handed_.size(); ++bin) {
      if ((unsent_bins_ & (1u << bin)) != 0) {
        const std::vector<double>& k = controller_->gains().gain_for_bin(bin);
        store_.set_learned(bin, k.data(), k.size());
      }
    }
    unsent_bins_ = 0;
    const std::string error = store_.save();
    emit(error.empty() ? "gains saved to " + store_.path()
                       : "gain save FAILED (the previous file is intact): " + error);
    error.empty() ? ++saver_counters_.gains_saved : ++saver_counters_.gain_save_failures;
  }
}

DaemonResult Daemon::run(const DaemonOptions& options) {
  log_ = options.log ? options.log : [](const std::string& line) { std::cerr << line << '\n'; };
  threads_stop_.store(false);
  logger_ = std::thread([this] { logger_main(); });
  saver_ = std::thread([this] { saver_main(); });
  MonotonicClock& clock = bridge_.clock();
  DaemonResult result;
  log_gain_load();
  if (!bring_up_pwm(options, result)) {
    stop_threads();
    return result;
  }
  notifier_->ready();
  notifier_->status("running");

  Tick tick = timer_.start();
  health_window_start_ns_ = tick.wake_ns;
  int exit_code = 0;
  const char* reason = "stopped";
  for (;;) {
    if (options.stop != nullptr && options.stop->load(std::memory_order_relaxed)) {
      reason = "stop requested (signal)";
      break;
    }
    if (options.max_ticks != 0 && counters_.ticks >= options.max_ticks) {
      reason = "tick limit reached";
      break;
    }
    if (begin_observer_) {
      begin_observer_(*this);
    }
    using Steady = std::chrono::steady_clock;
    const Steady::time_point p0 = Steady::now();
    const ReadStatus read = input_.read(clock.now_ns(), inputs_);
    control::ControllerInput& in = inputs_.controller;
    const std::int64_t epoch_us = in.now_epoch_us;
    const Steady::time_point p1 = Steady::now();
    feed_estimator(inputs_);
    if (options.state_reference != nullptr) {
      in.reference_valid = options.state_reference->lateral_state(0.0, &in.reference_x);
    }
    output_.step(in.now_us);
    in.dt_s = tick_interval_s(in.now_us);
    in.shell_faults = shell_faults(read, tick);
    in.window_result = take_window_result();
    const Steady::time_point p2 = Steady::now();
    const control::ControllerOutput& o = controller_->tick(in);
    window_awaited_ = false;
    const Steady::time_point p3 = Steady::now();
    after_write(o, output_.write(o.actuator));
    if (options.wait_for_learning && window_awaited_) {
      wait_for_window_result();
    }

    ++counters_.ticks;
    const Steady::time_point p4 = Steady::now();
    log_events_of_tick(epoch_us);
    fill_telemetry(epoch_us, tick);
    const Steady::time_point p5 = Steady::now();
    const Steady::time_point stamps[] = {p0, p1, p2, p3, p4, p5};
    for (int s = 0; s < TickProfile::kStages; ++s) {
      profile_.ns[static_cast<std::size_t>(s)] =
          std::chrono::duration_cast<std::chrono::nanoseconds>(stamps[s + 1] - stamps[s]).count();
    }
    // The watchdog proves that the loop is alive — healthy or holding neutral on a fault — not
    // that the sensors are: a sensor outage is the controller's fault to handle (neutral, then
    // hold or exit per safety.on_fault), a stalled loop is systemd's to restart.
    notifier_->watchdog();
    if (observer_) {
      observer_(*this);
    }
    if (config_.safety.on_fault == SafetyConfig::OnFault::kExit && o.active_faults != 0 &&
        controller_->filter().initialised()) {
      exit_code = 3;
      reason = "fault with safety.on_fault: exit";
      break;
    }
    if (options.finished != nullptr && options.finished->load(std::memory_order_relaxed)) {
      reason = "simulation finished";
      break;
    }
    tick = timer_.wait_next(tick_sync_ ? &fix_sync_ : nullptr);
    if (tick_sync_ && fix_sync_.await_until_ns() > 0) {
      // Part of the sleep: the tick's work starts when its fix has come (or the margin has
      // passed). The gyro samples decoded meanwhile go into the filter as they come.
      const AwaitResult awaited = input_.await_fix(fix_sync_.awaited_fix_after_us(),
                                                   fix_sync_.await_until_ns(), inputs_, this);
      timer_.restart_compute(awaited.work_start_ns);
    }
  }
  shut_down(options, exit_code, reason);
  result.exit_code = exit_code;
  result.reason = reason;
  result.ticks = counters_.ticks;
  return result;
}

}  // namespace adpilot::runtime
