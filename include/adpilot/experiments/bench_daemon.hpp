// The daemon benchmark of `adpilot bench-daemon`: the unchanged daemon loop in real time against
// a bench bridge — the real CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME), a real
// pseudo-terminal read through the real SerialPort and fed at wall-clock times by a writer thread
// with Marvelmind frames (position 16 Hz, raw IMU 100 Hz) of a car driving straight at 0.3 m/s
// with a 2 cm weave (so the learner's data has rank), and the mock PCA9685 as the bus. Measured
// per configuration (12 / 100 Hz, with / without a CPU hog, SCHED_OTHER / SCHED_FIFO when
// permitted): tick compute time, wake-up jitter, the age of the position data at the PCA9685
// write, heap allocations per tick on the loop thread, and resident memory.
// A benchmark, never a test: the numbers depend on the machine and its load.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/loop_timer.hpp"
#include "adpilot/runtime/realtime.hpp"

namespace adpilot::experiments {

struct BenchCase {
  double rate_hz = 12.0;
  bool hog = false;   // one spinning thread per core beside the loop
  bool fifo = false;  // the loop thread under SCHED_FIFO 80 with mlockall
  // runtime.tick_sync: fix (each tick just after a fix's expected arrival), else the grid.
  bool fix_sync = false;
};

// Percentiles of a duration histogram, ns.
struct BenchStats {
  std::int64_t p50 = 0, p99 = 0, max = 0;
  std::uint64_t n = 0;
};
BenchStats stats_of(const runtime::DurationHistogram& h);

struct BenchCaseResult {
  BenchCase c;
  double seconds = 0.0;
  double period_s = 0.0;
  std::uint64_t ticks = 0;
  BenchStats compute, jitter, fix_age, fix_age_true;
  // runtime.tick_sync: fix: the ticks the sync placed (locked onto the stream) and the others
  // (start-up until it locks: at least four fix intervals and the device clock's map).
  BenchStats fix_age_placed;
  std::uint64_t ticks_unplaced = 0;
  std::uint64_t overruns = 0, missed = 0;
  std::uint64_t allocations = 0, ticks_allocating = 0, max_allocations = 0;
  std::uint64_t learning_ticks = 0;
  BenchStats learning_compute;
  // compute by stage (runtime::Daemon::TickProfile: read, estimate, control, write, publish).
  std::array<BenchStats, runtime::Daemon::TickProfile::kStages> stages{};
  std::uint64_t fixes = 0, imu = 0, positions_written = 0, imu_written = 0, pty_dropped = 0;
  // What the writer had written when the last tick ended (the daemon's counts are compared
  // with these: frames written later were never read).
  std::uint64_t positions_at_last_tick = 0, imu_at_last_tick = 0;
  std::uint64_t fault_activations = 0;
  std::string learn_message;
  bool realtime_ok = true;
  std::string realtime_report;
  long rss_kb = 0, hwm_kb = 0;
  int exit_code = 0;
  std::string reason;
};

// The real daemon on a bench, from a loaded configuration: no simulator section (learning from
// the estimator, as on the car), no scheduled requests, no LCM (telemetry frames are still filled
// every tick, just not published), engaged at start, learning on, and a fault holds neutral
// instead of ending the run.
runtime::DaemonConfig bench_config(runtime::DaemonConfig base);

// The loop thread's real-time request under SCHED_FIFO (policy warn: a refused step is reported).
runtime::RealtimeRequest bench_fifo_request();

// Whether this process may run SCHED_FIFO, probed on a throw-away thread; `report` gets the
// set-up's report.
bool probe_sched_fifo(runtime::RealtimeReport* report);

// Every configuration: 12 Hz on the grid and fix-synchronous, 100 Hz on the grid (a 16 Hz
// stream is slower than that loop: nothing to synchronise), without and with the hog,
// SCHED_OTHER and (if `fifo`) SCHED_FIFO.
std::vector<BenchCase> bench_cases(bool fifo);

// Runs one configuration: hog threads (if any), then the daemon on its own loop thread for
// `seconds` of wall-clock time, its gain file at `gains_path` (removed first, so every case
// learns once), starting from `base`. `verbose`: the daemon's event log to stderr.
BenchCaseResult run_bench_case(const runtime::DaemonConfig& base, const BenchCase& c,
                               double seconds, const std::string& gains_path, bool verbose);

}  // namespace adpilot::experiments
