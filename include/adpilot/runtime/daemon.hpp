// adpilotd's imperative shell around the Controller (controller.hpp): one loop that, every
// tick, reads its inputs (InputStage::read: Marvelmind bytes, inbound LCM, joystick), runs the
// controller, writes its outputs (OutputStage::write: the PCA9685), fills telemetry, pings the
// service manager, and keeps time on an absolute grid. The same loop runs on the car and in the
// simulator: only the Bridge that supplies the devices differs (bridge.hpp).
//
// Lifecycle: construct (loads gains, validates, allocates everything) → run() (brings the
// PCA9685 up with outputs neutral, real-time set-up already done by the caller, READY=1, loop)
// → returns after a stop request, the bridge's end, or a fault with safety.on_fault: exit.
// Failure policy (docs/architecture.md): any fault drives the outputs neutral first, then it is
// reported (event log + health telemetry), then the daemon holds or exits non-zero.
//
// Non-real-time work runs on two helper threads: the event logger (formats the fixed-size
// events the loop pushes into a ring, e.g. to the journal) and the gain saver (persists accepted
// gains atomically). The loop itself never allocates after run() has started (asserted in
// tests/daemon), never logs directly and never touches a file.
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "adpilot/control/controller.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/ident/raw_window.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/fix_sync.hpp"
#include "adpilot/runtime/gain_store.hpp"
#include "adpilot/runtime/input_stage.hpp"
#include "adpilot/runtime/loop_timer.hpp"
#include "adpilot/runtime/output_stage.hpp"
#include "adpilot/runtime/state_reference.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/spsc.hpp"

namespace adpilot::telemetry {
class Telemetry;
}

namespace adpilot::runtime {

// Service-manager notifications (systemd's sd_notify in adpilotd; a no-op elsewhere). Calls come
// from the loop thread and must be RT-safe (no allocation).
class ServiceNotifier {
 public:
  virtual ~ServiceNotifier() = default;
  virtual void ready() noexcept {}
  virtual void watchdog() noexcept {}
  virtual void status(const char* text) noexcept { (void)text; }
  virtual void stopping() noexcept {}
};

// One entry of the decision / fault log. Plain data: the loop pushes it into a ring.
struct DaemonEvent {
  enum class Kind : std::uint8_t {
    kStarted,          // lane
    kPwmReady,         // prescale, frequency_hz (achieved)
    kEngaged,          // engaged
    kEngageRefused,    // fault_bits that refused an ENGAGE (the pre-arm checks)
    kFaultRaised,      // fault_bits that became active
    kFaultCleared,     // fault_bits that cleared
    kManoeuvre,        // phase, previous_phase, abort_reason, lane (the target lane)
    kRequest,          // request, outcome
    kLearned,          // bin, learn_status, accepted, iterations, value = K (n entries)
    kGainsSaved,       // learned_bins; text in the saver's own log line
    kGainsSaveFailed,  // (the saver logs the message)
    kStopping,         // exit_code, text
    kDepth,            // emergency_stop (else a change left is requested), value = centre, left,
                       // right (m)
    kPlatoon,          // platooning, platoon_fault, value = distance, spacing d, speed command
  };
  Kind kind = Kind::kStarted;
  std::int64_t utime_us = 0;  // epoch µs
  std::uint64_t tick = 0;
  // What the event says; which fields a kind uses is listed above.
  std::int32_t lane = 0;
  std::int32_t prescale = 0;
  double frequency_hz = 0.0;
  bool engaged = false;
  std::uint32_t fault_bits = 0;
  safety::Phase phase{};
  safety::Phase previous_phase{};
  safety::AbortReason abort_reason{};
  safety::Request request{};
  safety::RequestOutcome outcome{};
  std::int32_t bin = 0;
  adp::LearnStatus learn_status{};
  bool accepted = false;
  bool trial_started = false;  // kLearned: the gain passed the model checks and is on trial
  bool trial_ended = false;    // kLearned: its trial ended (accepted: passed, else breached)
  std::int32_t iterations = 0;
  std::int32_t learned_bins = 0;
  std::int32_t exit_code = 0;
  bool emergency_stop = false;
  bool platooning = false;
  follow::PlatoonFault platoon_fault{};
  std::array<double, control::kMaxGainSize> value{};
  int n = 4;              // entries of value in use (kLearned: the gain size)
  const char* text = "";  // static text (a learner message, a reason)
};

// Formats an event as one log line (not RT-safe: allocates).
std::string to_string(const DaemonEvent& event);

struct DaemonOptions {
  std::uint64_t max_ticks = 0;              // 0 = until stopped
  const std::atomic<bool>* stop = nullptr;  // set by SIGTERM / SIGINT
  // Set when the run's input ends (the simulator's sim.duration_s, SimBridge::finished()): the
  // loop ends after the tick it is seen in, with reason "simulation finished".
  const std::atomic<bool>* finished = nullptr;
  // An external measurement of the lateral state for control.learning_state: supplied (the
  // simulator's true state); null on the car. Must outlive run().
  const StateReference* state_reference = nullptr;
  std::int64_t pwm_bring_up_timeout_us = 2'000'000;
  int neutral_ticks_on_exit = 3;  // ticks of neutral pulses written before exit
  // Receives every formatted event line (logger thread). Default: stderr.
  std::function<void(const std::string&)> log;
  // The simulator only (its clock is virtual): after handing a raw window over for learning
  // (control.learn_from: window) the loop waits for the result, so that it arrives at the same
  // tick whatever the machine's speed. On the car the loop never waits.
  bool wait_for_learning = false;
};

// Counters the shell keeps (health telemetry and tests).
struct DaemonCounters {
  std::uint64_t ticks = 0;
  std::uint64_t serial_bytes = 0;
  std::uint64_t serial_errors = 0;  // reads returning kDisconnected / kError
  std::uint64_t fixes = 0, imu_samples = 0;
  std::uint64_t pwm_writes = 0, pwm_write_failures = 0;
  std::uint64_t neighbour_messages = 0, commands = 0, depth_messages = 0, leader_messages = 0;
  std::uint64_t events_dropped = 0;  // log ring full
  std::uint64_t fault_activations = 0;
  std::uint64_t gains_saved = 0, gain_save_failures = 0;
  // Raw learning windows: written by the saver thread, failed writes, and windows the loop could
  // not hand over (the writer still busy with the previous one).
  std::uint64_t windows_written = 0, window_write_failures = 0, windows_dropped = 0;
};

struct DaemonResult {
  int exit_code = 0;  // 0 stopped or finished; 1 setup failed; 3 fault with on_fault: exit
  std::string reason;
  std::uint64_t ticks = 0;
};

class Daemon : private EarlySink {
 public:
  // Setup: loads the gain file (a corrupt or foreign file is reported and ignored), builds the
  // controller and the PCA9685 driver. Throws std::invalid_argument / std::runtime_error with a
  // clear message on a bad configuration. `telemetry` and `notifier` may be null; both, and the
  // bridge, must outlive the daemon.
  Daemon(const DaemonConfig& config, Bridge& bridge, telemetry::Telemetry* telemetry,
         ServiceNotifier* notifier);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Runs the loop on the calling thread (which the caller has already given its real-time
  // set-up). Returns when stopped; outputs are neutral on return.
  DaemonResult run(const DaemonOptions& options);

  const control::Controller& controller() const noexcept { return *controller_; }
  // The loop's counters and its input and output stages'.
  DaemonCounters counters() const noexcept;
  // Where the last tick's time went, stage by stage (steady clock, ns; adpilot bench-daemon's
  // breakdown): read = serial and LCM input (InputStage::read), estimate = the samples into the
  // pose filter and the tick's other inputs (shell faults, the helper's result), control =
  // Controller::tick (estimate, decide, control law, learning, actuator),
  // write = the PCA9685 write and what follows it, publish = the event log queue and the
  // telemetry frames.
  struct TickProfile {
    static constexpr int kStages = 5;
    std::array<std::int64_t, kStages> ns{};
    static const char* stage_name(int i) noexcept {
      static const char* const names[kStages] = {"read", "estimate", "control", "write", "publish"};
      return i >= 0 && i < kStages ? names[i] : "?";
    }
  };
  const TickProfile& tick_profile() const noexcept { return profile_; }
  const drivers::Pca9685& pca9685() const noexcept { return output_.chip(); }
  const LoopTimer& timer() const noexcept { return timer_; }
  // runtime.tick_sync: fix: where the stream's fixes are expected (null on the grid).
  const FixSync* fix_sync() const noexcept { return tick_sync_ ? &fix_sync_ : nullptr; }
  const GainLoadResult& gain_load_result() const noexcept { return gain_load_; }
  // The last telemetry frames filled (tests and the simulator's summary).
  const adpilot::vehicle_state_t& last_state() const noexcept { return state_msg_; }
  const adpilot::actuator_command_t& last_actuator() const noexcept { return actuator_msg_; }
  const adpilot::adp_status_t& last_adp() const noexcept { return adp_msg_; }
  const adpilot::gap_status_t& last_gap() const noexcept { return gap_msg_; }
  const adpilot::health_t& last_health() const noexcept { return health_msg_; }
  // Every tick's work, for tests: called on the loop thread after the outputs were written.
  void set_tick_observer(std::function<void(const Daemon&)> observer) {
    observer_ = std::move(observer);
  }
  // Called on the loop thread when a tick's work begins (after the sleep), so a test can bracket
  // exactly the loop's own work (e.g. count its heap allocations).
  void set_tick_begin_observer(std::function<void(const Daemon&)> observer) {
    begin_observer_ = std::move(observer);
  }

 private:
  // The steps of run(): start, one tick's input and after-write steps, stop.
  void log_gain_load();
  bool bring_up_pwm(const DaemonOptions& options, DaemonResult& result);
  void feed_estimator(const Inputs& in) noexcept;
  void feed(const InputSample& sample) noexcept override;  // one sample; also EarlySink's
  double tick_interval_s(std::int64_t now_us) noexcept;
  std::uint32_t shell_faults(const ReadStatus& read, const Tick& tick) const noexcept;
  void after_write(const control::ControllerOutput& o, const WriteStatus& written) noexcept;
  void shut_down(const DaemonOptions& options, int exit_code, const char* reason);
  void fill_telemetry(std::int64_t epoch_us, const Tick& tick) noexcept;
  void fill_state(const control::ControllerOutput& o, std::int64_t epoch_us,
                  std::int64_t tick_no) noexcept;
  void fill_actuator(const control::ControllerOutput& o, std::int64_t epoch_us,
                     std::int64_t tick_no) noexcept;
  void fill_adp(const control::ControllerOutput& o, std::int64_t epoch_us) noexcept;
  void fill_gap(const control::ControllerOutput& o, std::int64_t epoch_us) noexcept;
  void record_period(const Tick& tick) noexcept;
  void fill_health(const control::ControllerOutput& o, std::int64_t epoch_us, std::int64_t tick_no,
                   const Tick& tick) noexcept;
  void log_event(const DaemonEvent& e) noexcept;
  void log_events_of_tick(std::int64_t epoch_us) noexcept;
  void logger_main();
  void saver_main();
  void stop_threads();

  DaemonConfig config_;
  Bridge& bridge_;
  telemetry::Telemetry* telemetry_;
  ServiceNotifier* notifier_;
  ServiceNotifier null_notifier_;
  // The gain file: loaded here before the threads start, then only the saver thread's. The
  // controller's schedule (a copy of what was loaded) is the one source of the gains in use.
  GainStore store_;
  GainLoadResult gain_load_;
  std::string gain_cleanup_;  // orphan temp files removed at start (log line; empty: none)
  std::vector<std::string> model_restore_log_;  // restore_bin_models()'s lines, logged at start
  std::unique_ptr<control::Controller> controller_;
  InputStage input_;
  OutputStage output_;
  Inputs inputs_;  // this tick's, filled by input_.read (a member: it holds the sample buffer)
  LoopTimer timer_;
  bool tick_sync_;    // runtime.tick_sync: fix
  FixSync fix_sync_;  // fed with every position frame's time, places the next tick
  std::int64_t previous_tick_us_ = -1;  // the tick interval (dt) with fix-synchronous ticks
  bool last_platooning_ = false;
  int last_platoon_fault_ = 0;
  bool last_emergency_ = false;
  DaemonCounters counters_;  // the loop's own; counters() adds the stages' and the saver's
  struct SaverCounters {     // counted on the saver thread, read on the loop thread
    std::atomic<std::uint64_t> gains_saved{0}, gain_save_failures{0};
    std::atomic<std::uint64_t> windows_written{0}, window_write_failures{0};
  };
  SaverCounters saver_counters_;
  // Telemetry frames, filled in place.
  adpilot::vehicle_state_t state_msg_{};
  adpilot::actuator_command_t actuator_msg_{};
  adpilot::adp_status_t adp_msg_{};
  adpilot::gap_status_t gap_msg_{};
  adpilot::health_t health_msg_{};
  std::int64_t health_window_start_ns_ = 0;
  std::int64_t last_wake_ns_ = 0;
  double period_sum_us_ = 0.0, period_min_us_ = 0.0, period_max_us_ = 0.0;
  int period_count_ = 0;
  std::int32_t window_ticks_ = 0;
  std::array<char, 160> status_text_{};
  // Previous-tick state for the event log.
  safety::Phase last_phase_ = safety::Phase::kKeepLane;
  bool last_engaged_ = false;
  std::function<void(const Daemon&)> observer_;
  TickProfile profile_;
  std::function<void(const Daemon&)> begin_observer_;
  // Logger thread.
  telemetry::SpscRing<DaemonEvent, 256> events_;
  std::function<void(const std::string&)> log_;
  // log_ is called from the loop, the logger and the saver thread: one line at a time (the
  // callback is the caller's and need not be thread-safe).
  std::mutex log_mutex_;
  void emit(const std::string& line);
  // Gain saver thread: the loop copies an accepted bin's gain from the controller's schedule into
  // handed_[bin] (try_lock only; a bin whose copy could not be made yet stays in unsent_bins_
  // and is copied, then current, on a later tick); the saver takes every full entry, sets it in
  // store_ and saves once.
  struct HandedGain {
    bool full = false;
    std::array<double, control::kMaxGainSize> k{};
  };
  void hand_over_gains() noexcept;
  std::mutex handed_mutex_;
  std::array<HandedGain, control::Controller::kMaxBins> handed_{};  // guarded by handed_mutex_
  std::uint32_t unsent_bins_ = 0;  // bit b: bin b accepted, not yet handed over (loop only)
  static_assert(control::Controller::kMaxBins <= 32, "unsent_bins_ has one bit per bin");
  // Raw learning windows (daemon_windows.cpp): the loop copies a completed window into
  // window_mailbox_ (try_lock only, fixed capacity), the saver thread writes it to windows_dir_.
  struct WindowInfo {
    int bin = 0;
    int attempt = 0;
    bool accepted = false;
    bool awaited = false;  // control.learn_from: window: the bin waits for its result
    std::uint64_t tick = 0;
  };
  void hand_over_window(const control::ControllerOutput& o) noexcept;
  bool write_pending_window();
  // control.learn_from: window: the saver thread learns from the window it wrote and posts the
  // result; the loop takes it (try_lock) into window_result_ for the next tick's input.
  // Returns "accepted" or the refusal reason.
  std::string learn_from_window(const ident::RawWindow& window, const WindowInfo& info);
  // Start-up: the identified model of each loaded learned gain, from the window that gave it.
  void restore_bin_models();
  const control::WindowResult* take_window_result() noexcept;
  void wait_for_window_result();  // DaemonOptions::wait_for_learning (the simulator)
  struct ResultMailbox {
    bool full = false;
    control::WindowResult result;
    std::array<char, 192> reason{};
  };
  ResultMailbox result_mailbox_;          // guarded by window_mutex_
  ResultMailbox window_result_;           // the loop's copy
  bool window_awaited_ = false;           // handed over this tick, result awaited
  std::condition_variable result_ready_;  // DaemonOptions::wait_for_learning

  std::mutex window_mutex_;
  bool window_full_ = false;
  WindowInfo window_info_;
  control::WindowRecorder window_mailbox_;
  control::WindowRecorder window_scratch_;  // the saver thread's copy
  std::string windows_dir_;
  std::atomic<bool> threads_stop_{false};
  std::mutex wake_mutex_;
  std::condition_variable wake_;
  std::thread logger_;
  std::thread saver_;
};

}  // namespace adpilot::runtime
