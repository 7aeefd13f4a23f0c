// Loop timer on a fake clock: grid alignment without drift, overrun accounting and skip-ahead,
// streaks, histogram percentiles, and no heap allocation per tick.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/runtime/loop_timer.hpp"

using namespace adpilot::runtime;

namespace {

constexpr std::int64_t kMs = 1000000;
constexpr std::int64_t kUs = 1000;

// Time moves only when the test says so; a sleep jumps to its deadline plus a scripted latency.
class FakeClock final : public MonotonicClock {
 public:
  explicit FakeClock(std::int64_t start_ns) : now_(start_ns) {}
  std::int64_t now_ns() const override { return now_; }
  void sleep_until_ns(std::int64_t deadline_ns) override {
    ++sleeps;
    now_ = std::max(now_, deadline_ns) + wake_latency_ns;
  }
  void advance(std::int64_t ns) { now_ += ns; }

  std::int64_t wake_latency_ns = 0;
  int sleeps = 0;

 private:
  std::int64_t now_;
};

}  // namespace

TEST_CASE("Ticks stay on the absolute grid t0 + k*period, lateness does not accumulate") {
  FakeClock clock(5 * kMs);
  clock.wake_latency_ns = 50 * kUs;
  LoopTimer timer(clock, 10 * kMs);
  const Tick first = timer.start();
  CHECK(first.index == 0);
  const std::int64_t t0 = first.wake_ns;
  Tick t;
  for (int k = 1; k <= 1000; ++k) {
    clock.advance(2 * kMs);  // compute
    t = timer.wait_next();
    REQUIRE(t.deadline_ns == t0 + k * 10 * kMs);
    REQUIRE(t.lateness_ns == 50 * kUs);
    REQUIRE(t.compute_ns == 2 * kMs);
    REQUIRE(t.missed_periods == 0);
  }
  CHECK(t.index == 1000);
  const LoopHealth h = timer.health();
  CHECK(h.ticks == 1001);
  CHECK(h.overruns == 0);
  CHECK(h.missed_deadlines == 0);
  CHECK(h.jitter.max_ns == 50 * kUs);
  CHECK(h.compute.p50_ns == Approx(2 * kMs).epsilon(1.0 / 16));
  CHECK(h.compute.max_ns == 2 * kMs);
  CHECK(h.jitter.samples == 1000);
}

TEST_CASE("An overrun skips the missed periods and wakes on the next grid point") {
  FakeClock clock(0);
  LoopTimer timer(clock, 10 * kMs);
  timer.start();
  clock.advance(25 * kMs);  // deadline at 10 ms missed; the grid point at 20 ms passed too
  const Tick t = timer.wait_next();
  CHECK(t.missed_periods == 2);
  CHECK(t.deadline_ns == 30 * kMs);
  CHECK(t.wake_ns == 30 * kMs);
  CHECK(t.index == 3);
  CHECK(t.overrun_streak == 1);
  CHECK(t.compute_ns == 25 * kMs);

  clock.advance(1 * kMs);
  const Tick next = timer.wait_next();
  CHECK(next.deadline_ns == 40 * kMs);
  CHECK(next.overrun_streak == 0);
  const LoopHealth h = timer.health();
  CHECK(h.overruns == 1);
  CHECK(h.missed_deadlines == 2);
  CHECK(h.max_overrun_streak == 1);
}

TEST_CASE("Finishing exactly at the deadline is not an overrun") {
  FakeClock clock(0);
  LoopTimer timer(clock, 10 * kMs);
  timer.start();
  clock.advance(10 * kMs);
  const Tick t = timer.wait_next();
  CHECK(t.missed_periods == 0);
  CHECK(t.deadline_ns == 10 * kMs);
  CHECK(timer.health().overruns == 0);
}

TEST_CASE("Run-immediately policy starts the late tick at once, then continues on the grid") {
  FakeClock clock(0);
  LoopTimer timer(clock, 10 * kMs, OverrunPolicy::kRunImmediately);
  timer.start();
  clock.advance(25 * kMs);
  const int sleeps_before = clock.sleeps;
  const Tick t = timer.wait_next();
  CHECK(clock.sleeps == sleeps_before);  // no sleep
  CHECK(t.missed_periods == 1);          // the 10 ms point; the 20 ms tick runs late
  CHECK(t.deadline_ns == 20 * kMs);
  CHECK(t.wake_ns == 25 * kMs);
  CHECK(t.lateness_ns == 5 * kMs);
  clock.advance(1 * kMs);
  const Tick next = timer.wait_next();
  CHECK(next.deadline_ns == 30 * kMs);
  CHECK(next.wake_ns == 30 * kMs);
}

TEST_CASE("The overrun streak counts consecutive overruns and resets on a tick in time") {
  FakeClock clock(0);
  LoopTimer timer(clock, 10 * kMs);
  timer.start();
  for (std::uint32_t i = 1; i <= 3; ++i) {
    clock.advance(12 * kMs);
    const Tick t = timer.wait_next();
    CHECK(t.overrun_streak == i);
  }
  clock.advance(1 * kMs);
  CHECK(timer.wait_next().overrun_streak == 0);
  const LoopHealth h = timer.health();
  CHECK(h.overrun_streak == 0);
  CHECK(h.max_overrun_streak == 3);
  CHECK(h.overruns == 3);
  CHECK(h.missed_deadlines == 3);
}

TEST_CASE("A non-positive period is rejected at set-up") {
  FakeClock clock(0);
  CHECK_THROWS_AS(LoopTimer(clock, 0), std::invalid_argument);
  CHECK_THROWS_AS(LoopTimer(clock, -1), std::invalid_argument);
}

TEST_CASE("Histogram bins bracket every value with under 1/16 relative width") {
  const std::int64_t values[] = {0,
                                 1,
                                 15,
                                 16,
                                 17,
                                 31,
                                 32,
                                 33,
                                 1000,
                                 123456,
                                 999999999,
                                 1LL << 40,
                                 (1LL << 40) + 12345,
                                 std::numeric_limits<std::int64_t>::max()};
  int previous_bin = -1;
  for (std::int64_t v : values) {
    const int b = DurationHistogram::bin_of(v);
    REQUIRE(b >= 0);
    REQUIRE(b < DurationHistogram::kBins);
    REQUIRE(b >= previous_bin);  // monotonic
    previous_bin = b;
    REQUIRE(DurationHistogram::bin_upper_ns(b) >= v);
    if (b > 0) {
      REQUIRE(DurationHistogram::bin_upper_ns(b - 1) < v);
    }
    if (v >= 16) {
      REQUIRE(static_cast<double>(DurationHistogram::bin_upper_ns(b) - v) <=
              static_cast<double>(v) / 16.0);
    }
  }
}

TEST_CASE("Histogram percentiles of 1..1000 us are within the bin resolution, max is exact") {
  DurationHistogram h;
  CHECK(h.percentile_ns(0.5) == 0);
  for (int i = 1000; i >= 1; --i) {
    h.record(i * kUs);
  }
  h.record(-5);  // a clock step back counts as 0
  CHECK(h.count() == 1001);
  CHECK(h.min_ns() == 0);
  CHECK(h.max_ns() == 1000 * kUs);
  CHECK(static_cast<double>(h.percentile_ns(0.5)) == Approx(500 * kUs).epsilon(1.0 / 16));
  CHECK(static_cast<double>(h.percentile_ns(0.99)) == Approx(990 * kUs).epsilon(1.0 / 16));
  CHECK(h.percentile_ns(1.0) == 1000 * kUs);
  CHECK(h.percentile_ns(0.0) == 0);
  const DurationSummary s = summarize(h);
  CHECK(s.p50_ns <= s.p99_ns);
  CHECK(s.p99_ns <= s.max_ns);
  h.reset();
  CHECK(h.count() == 0);
  CHECK(h.max_ns() == 0);
}

TEST_CASE("reset_statistics clears the distributions but keeps the overrun counters") {
  FakeClock clock(0);
  LoopTimer timer(clock, 10 * kMs);
  timer.start();
  clock.advance(15 * kMs);
  timer.wait_next();
  timer.reset_statistics();
  const LoopHealth h = timer.health();
  CHECK(h.jitter.samples == 0);
  CHECK(h.compute.samples == 0);
  CHECK(h.overruns == 1);
}

TEST_CASE("A tick with statistics update and health snapshot does not allocate") {
  FakeClock clock(0);
  clock.wake_latency_ns = 30 * kUs;
  LoopTimer timer(clock, 10 * kMs);
  timer.start();
  std::uint64_t sink = 0;
  adpilot::alloc::AllocationCounter allocations;
  for (int k = 0; k < 2000; ++k) {
    clock.advance((k % 7 == 0 ? 13 : 3) * kMs);  // some overruns too
    const Tick t = timer.wait_next();
    const LoopHealth h = timer.health();
    sink += t.index + h.jitter.p99_ns;
    if (k % 500 == 0) {
      timer.reset_statistics();
    }
  }
  CHECK(allocations.count() == 0);
  CHECK(sink > 0);
}

TEST_CASE("The POSIX clock wakes at or after each absolute deadline") {
  PosixMonotonicClock clock;
  LoopTimer timer(clock, 1 * kMs);  // 5 real ticks: 5 ms of wall time
  timer.start();
  for (int k = 0; k < 5; ++k) {
    const Tick t = timer.wait_next();
    CHECK(t.wake_ns >= t.deadline_ns);
  }
  CHECK(clock.now_ns() > 0);
}
