// Absolute-deadline periodic loop: the loop sleeps until the next point of a
// fixed time grid with clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), so compute time and
// wake-up lateness never accumulate as drift. Overruns are counted (missed deadlines, streak) and
// missed periods are skipped, never replayed. Jitter (wake-up lateness) and compute time go into
// fixed-size log-linear histograms for health telemetry: no heap allocation per tick.
#pragma once

#include <array>
#include <cstdint>

namespace adpilot::runtime {

// The time source the loop runs on; injected so that tests use a fake clock and never sleep.
class MonotonicClock {
 public:
  virtual ~MonotonicClock() = default;
  // Monotonic time [ns]. RT-safe.
  virtual std::int64_t now_ns() const = 0;
  // Blocks until now_ns() >= deadline_ns (returns at once if it already is). RT-safe (a syscall,
  // no allocation); EINTR is retried inside.
  virtual void sleep_until_ns(std::int64_t deadline_ns) = 0;
};

// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME).
class PosixMonotonicClock final : public MonotonicClock {
 public:
  std::int64_t now_ns() const override;
  void sleep_until_ns(std::int64_t deadline_ns) override;
};

// Distribution of non-negative durations [ns] in a fixed-size log-linear histogram: exact below
// 16 ns, then 16 sub-bins per power of two, so every percentile is reported with a relative error
// below 1/16 (6.25 %) over the whole int64 range. min, max, count and mean are exact.
// record() and the queries are RT-safe: O(1) / O(bins), no allocation, no system call.
class DurationHistogram {
 public:
  static constexpr int kSubBits = 4;
  static constexpr int kSubBins = 1 << kSubBits;     // 16
  static constexpr int kBins = (63 - 3) * kSubBins;  // covers values up to INT64_MAX

  // Negative values (a clock going backwards) are recorded as 0.
  void record(std::int64_t value_ns);
  void reset();

  std::uint64_t count() const { return count_; }
  std::int64_t min_ns() const { return count_ == 0 ? 0 : min_ns_; }
  std::int64_t max_ns() const { return max_ns_; }
  double mean_ns() const;
  // Smallest recorded bin edge v such that at least q·count values are <= v, clamped to
  // [min, max]; 0 when empty. q in [0, 1].
  std::int64_t percentile_ns(double q) const;

  // Bin helpers (exposed for tests).
  static int bin_of(std::int64_t value_ns);
  static std::int64_t bin_upper_ns(int bin);

 private:
  std::array<std::uint32_t, kBins> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t min_ns_ = 0;
  std::int64_t max_ns_ = 0;
  double sum_ns_ = 0.0;
};

// p50 / p99 / max of one distribution, as published in health telemetry [ns].
struct DurationSummary {
  std::int64_t p50_ns = 0;
  std::int64_t p99_ns = 0;
  std::int64_t max_ns = 0;
  std::uint64_t samples = 0;
};

DurationSummary summarize(const DurationHistogram& h);

// What to do when a tick's compute ran past the next deadline.
enum class OverrunPolicy {
  // Sleep to the next grid point after now: the loop stays phase-aligned, the missed periods are
  // dropped (default; cyclictest / ros2_control style).
  kSkipToNextPeriod,
  // Start the next tick at once (late), then continue on the grid after now.
  kRunImmediately,
};

// One wake-up of the loop.
struct Tick {
  std::uint64_t index = 0;           // 0 for the tick that start() begins
  std::int64_t deadline_ns = 0;      // the grid point this tick was scheduled for
  std::int64_t wake_ns = 0;          // when it actually started
  std::int64_t lateness_ns = 0;      // wake_ns - deadline_ns (jitter sample)
  std::int64_t compute_ns = 0;       // compute time of the previous tick
  std::uint32_t missed_periods = 0;  // grid points skipped just before this tick
  std::uint32_t overrun_streak = 0;  // consecutive ticks whose compute ran past their deadline
};

// Counters and distributions for the health message.
struct LoopHealth {
  std::int64_t period_ns = 0;
  std::uint64_t ticks = 0;
  std::uint64_t overruns = 0;          // ticks whose compute ran past the next deadline
  std::uint64_t missed_deadlines = 0;  // grid points skipped in total
  std::uint32_t overrun_streak = 0;    // current
  std::uint32_t max_overrun_streak = 0;
  DurationSummary jitter;   // wake-up lateness, since start or reset_statistics()
  DurationSummary compute;  // compute time per tick, same window
};

// Where within its period a tick runs: an offset from its grid point (runtime/fix_sync.hpp puts
// it just after a position fix's expected arrival). RT-safe.
class TickPlacer {
 public:
  virtual ~TickPlacer() = default;
  // The offset [ns] for the tick of grid point grid_ns, |offset| < period_ns / 2; now_ns is the
  // end of the previous tick's compute.
  virtual std::int64_t offset_ns(std::int64_t grid_ns, std::int64_t period_ns,
                                 std::int64_t now_ns) noexcept = 0;
};

// Periodic loop on an absolute time grid t_k = t_0 + k·period. Usage:
//   timer.start();
//   while (running) { do_work(); const Tick t = timer.wait_next(); ... }
// wait_next() marks the end of the current tick's compute and returns at the start of the next.
// Not thread-safe: one loop thread owns it.
class LoopTimer {
 public:
  // period_ns > 0, else std::invalid_argument (setup time). The clock must outlive the timer.
  LoopTimer(MonotonicClock& clock, std::int64_t period_ns,
            OverrunPolicy policy = OverrunPolicy::kSkipToNextPeriod);

  // Begins tick 0 now; its deadline is now + period. RT-safe.
  Tick start();
  // Ends the current tick (records its compute time), accounts an overrun if the deadline has
  // passed, sleeps until the next tick and records its lateness. RT-safe: one clock read before
  // and after the sleep, histogram updates, no allocation. Calling it before start() starts.
  // With a placer the tick runs at its grid point plus the placer's offset (clamped to less
  // than half a period either way; at once if that time has passed); overruns, missed periods
  // and the index stay the grid's, lateness is measured from the placed time.
  Tick wait_next(TickPlacer* placer = nullptr);
  // The current tick's compute starts at start_ns (on this clock), not at its wake-up: after a
  // wait for its input that belongs to the sleep (InputStage::await_fix). RT-safe.
  void restart_compute(std::int64_t start_ns) noexcept { tick_start_ns_ = start_ns; }

  LoopHealth health() const;  // RT-safe (a copy of fixed-size counters)
  void reset_statistics();    // clears the histograms (per telemetry window); RT-safe
  const DurationHistogram& jitter() const { return jitter_; }
  const DurationHistogram& compute() const { return compute_; }
  std::int64_t period_ns() const { return period_ns_; }

 private:
  MonotonicClock& clock_;
  std::int64_t period_ns_;
  OverrunPolicy policy_;
  bool started_ = false;
  std::int64_t origin_ns_ = 0;      // t_0
  std::int64_t tick_start_ns_ = 0;  // wake time of the current tick
  std::int64_t next_deadline_ns_ = 0;
  std::uint64_t index_ = 0;
  std::uint64_t ticks_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t missed_ = 0;
  std::uint32_t streak_ = 0;
  std::uint32_t max_streak_ = 0;
  DurationHistogram jitter_;
  DurationHistogram compute_;
};

}  // namespace adpilot::runtime
