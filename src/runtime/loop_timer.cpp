// Absolute-deadline periodic loop with overrun accounting and allocation-free statistics.
#include "adpilot/runtime/loop_timer.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <ctime>
#include <limits>
#include <stdexcept>
#include <string>

namespace adpilot::runtime {

namespace {
constexpr std::int64_t kNsPerS = 1000000000;
}  // namespace

std::int64_t PosixMonotonicClock::now_ns() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void PosixMonotonicClock::sleep_until_ns(std::int64_t deadline_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  // TIMER_ABSTIME: a signal only interrupts the wait; retrying with the same absolute deadline
  // loses nothing (a relative sleep would drift by the time spent in the handler).
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// --- DurationHistogram ------------------------------------------------------------------------

int DurationHistogram::bin_of(std::int64_t value_ns) {
  if (value_ns < kSubBins) {
    return value_ns < 0 ? 0 : static_cast<int>(value_ns);
  }
  const auto v = static_cast<std::uint64_t>(value_ns);
  const int exponent = 63 - __builtin_clzll(v);  // floor(log2 v), >= kSubBits
  const int sub = static_cast<int>((v >> (exponent - kSubBits)) & (kSubBins - 1));
  return (exponent - kSubBits + 1) * kSubBins + sub;
}

std::int64_t DurationHistogram::bin_upper_ns(int bin) {
  if (bin < kSubBins) {
    return bin;
  }
  const int exponent = bin / kSubBins + kSubBits - 1;
  const int sub = bin % kSubBins;
  const std::uint64_t width = std::uint64_t{1} << (exponent - kSubBits);
  const std::uint64_t lower = static_cast<std::uint64_t>(kSubBins + sub) << (exponent - kSubBits);
  return static_cast<std::int64_t>(lower + (width - 1));
}

void DurationHistogram::record(std::int64_t value_ns) {
  if (value_ns < 0) {
    value_ns = 0;
  }
  std::uint32_t& b = bins_[static_cast<std::size_t>(bin_of(value_ns))];
  if (b != std::numeric_limits<std::uint32_t>::max()) {
    ++b;
  }
  if (count_ == 0 || value_ns < min_ns_) {
    min_ns_ = value_ns;
  }
  if (value_ns > max_ns_) {
    max_ns_ = value_ns;
  }
  ++count_;
  sum_ns_ += static_cast<double>(value_ns);
}

void DurationHistogram::reset() {
  bins_.fill(0);
  count_ = 0;
  min_ns_ = 0;
  max_ns_ = 0;
  sum_ns_ = 0.0;
}

double DurationHistogram::mean_ns() const {
  return count_ == 0 ? 0.0 : sum_ns_ / static_cast<double>(count_);
}

std::int64_t DurationHistogram::percentile_ns(double q) const {
  if (count_ == 0) {
    return 0;
  }
  if (!(q > 0.0)) {
    return min_ns();
  }
  if (q >= 1.0) {
    return max_ns_;
  }
  auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  if (target == 0) {
    target = 1;
  }
  std::uint64_t cumulative = 0;
  for (int i = 0; i < kBins; ++i) {
    cumulative += bins_[static_cast<std::size_t>(i)];
    if (cumulative >= target) {
      const std::int64_t upper = bin_upper_ns(i);
      return upper > max_ns_ ? max_ns_ : (upper < min_ns_ ? min_ns_ : upper);
    }
  }
  return max_ns_;  // only reachable if a saturated bin undercounted
}

DurationSummary summarize(const DurationHistogram& h) {
  DurationSummary s;
  s.p50_ns = h.percentile_ns(0.50);
  s.p99_ns = h.percentile_ns(0.99);
  s.max_ns = h.max_ns();
  s.samples = h.count();
  return s;
}

// --- LoopTimer --------------------------------------------------------------------------------

LoopTimer::LoopTimer(MonotonicClock& clock, std::int64_t period_ns, OverrunPolicy policy)
    : clock_(clock), period_ns_(period_ns), policy_(policy) {
  if (period_ns <= 0) {
    throw std::invalid_argument("LoopTimer: period must be > 0 ns, got " +
                                std::to_string(period_ns));
  }
}

Tick LoopTimer::start() {
  const std::int64_t now = clock_.now_ns();
  started_ = true;
  origin_ns_ = now;
  tick_start_ns_ = now;
  next_deadline_ns_ = now + period_ns_;
  index_ = 0;
  ticks_ = 1;
  Tick t;
  t.deadline_ns = now;
  t.wake_ns = now;
  return t;
}

Tick LoopTimer::wait_next(TickPlacer* placer) {
  if (!started_) {
    return start();
  }
  const std::int64_t end_of_compute = clock_.now_ns();
  Tick t;
  t.compute_ns = end_of_compute - tick_start_ns_;
  compute_.record(t.compute_ns);

  std::int64_t deadline = next_deadline_ns_;
  bool sleep = true;
  if (end_of_compute > deadline) {
    ++overruns_;
    ++streak_;
    if (streak_ > max_streak_) {
      max_streak_ = streak_;
    }
    const std::int64_t behind = (end_of_compute - deadline) / period_ns_;  // whole periods late
    if (policy_ == OverrunPolicy::kSkipToNextPeriod) {
      t.missed_periods = static_cast<std::uint32_t>(behind + 1);
      deadline += (behind + 1) * period_ns_;  // first grid point after now
    } else {
      t.missed_periods = static_cast<std::uint32_t>(behind);
      deadline += behind * period_ns_;  // the latest passed grid point, started late
      sleep = false;
    }
    missed_ += t.missed_periods;
  } else {
    streak_ = 0;
  }
  std::int64_t target = deadline;
  if (sleep && placer != nullptr) {
    const std::int64_t half = period_ns_ / 2;
    const std::int64_t offset =
        std::clamp(placer->offset_ns(deadline, period_ns_, end_of_compute), 1 - half, half - 1);
    target = std::max(deadline + offset, end_of_compute);
  }
  if (sleep) {
    clock_.sleep_until_ns(target);
  }
  const std::int64_t wake = sleep ? clock_.now_ns() : end_of_compute;
  t.deadline_ns = target;
  t.wake_ns = wake;
  t.lateness_ns = wake - target;
  jitter_.record(t.lateness_ns);
  t.overrun_streak = streak_;
  index_ = static_cast<std::uint64_t>((deadline - origin_ns_) / period_ns_);
  t.index = index_;
  ++ticks_;
  tick_start_ns_ = wake;
  next_deadline_ns_ = deadline + period_ns_;
  return t;
}

LoopHealth LoopTimer::health() const {
  LoopHealth h;
  h.period_ns = period_ns_;
  h.ticks = ticks_;
  h.overruns = overruns_;
  h.missed_deadlines = missed_;
  h.overrun_streak = streak_;
  h.max_overrun_streak = max_streak_;
  h.jitter = summarize(jitter_);
  h.compute = summarize(compute_);
  return h;
}

void LoopTimer::reset_statistics() {
  jitter_.reset();
  compute_.reset();
}

}  // namespace adpilot::runtime
