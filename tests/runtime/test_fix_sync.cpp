// Fix-synchronous tick placement (runtime/fix_sync.hpp) against a known stream: the period and
// phase it learns, where it places a 12 Hz loop's ticks against a 16 Hz stream (the independent
// truth: the stream's own arrival times), lost fixes, clock steps, a silent stream, a stream
// slower than the loop; and the LoopTimer's placed ticks.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "adpilot/runtime/fix_sync.hpp"
#include "adpilot/runtime/loop_timer.hpp"

using namespace adpilot::runtime;

namespace {

constexpr std::int64_t kFixPeriodUs = 62500;      // 16 Hz
constexpr std::int64_t kLoop12HzNs = 83'333'333;  // 12 Hz

// Arrival (host µs) of fix j of a stream starting at t0 with the given latency.
std::int64_t fix_us(std::int64_t t0, std::int64_t j) {
  return t0 + j * kFixPeriodUs;
}

}  // namespace

TEST_CASE(
    "FixSync learns a 16 Hz stream and places each 12 Hz tick at the fix nearest its grid "
    "point") {
  FixSync sync(2000, false);
  const std::int64_t t0 = 1'000'000;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> jitter(-300, 300);  // µs on each fix's mapped time
  for (int j = 0; j < 3; ++j) {
    sync.add_fix(fix_us(t0, j) + jitter(rng), 0);
    CHECK_FALSE(sync.locked(fix_us(t0, j)));  // fewer than kLockIntervals intervals
  }
  for (int j = 3; j < 40; ++j) {
    sync.add_fix(fix_us(t0, j) + jitter(rng), 0);
  }
  const std::int64_t last = fix_us(t0, 39);
  REQUIRE(sync.locked(last));
  CHECK(sync.period_us() == Approx(kFixPeriodUs).epsilon(0.01));
  // Grid points of the loop after the last fix: each tick goes to the expected arrival of the
  // fix nearest to it (truth: the stream's schedule) plus the 2 ms margin.
  for (int k = 1; k <= 6; ++k) {
    const std::int64_t grid_ns = (last + 10'000) * 1000 + k * kLoop12HzNs;
    const std::int64_t now_ns = (last + 1000) * 1000;
    const std::int64_t off = sync.offset_ns(grid_ns, kLoop12HzNs, now_ns);
    // The nearest fix by the true schedule.
    const double j = std::round((grid_ns / 1000.0 - 2000.0 - t0) / kFixPeriodUs);
    const double expected_ns = (t0 + j * kFixPeriodUs + 2000.0) * 1000.0;
    CHECK(std::abs(grid_ns + off - expected_ns) < 2.0e6);  // within the jitter's effect, 2 ms
    CHECK(std::abs(off) < kLoop12HzNs / 2);
    CHECK(sync.placed());
    CHECK(sync.await_until_ns() == 0);  // the simulator's kind of port does not wait
  }
}

TEST_CASE("On a port that waits the tick wakes before the expected arrival and awaits that fix") {
  FixSync sync(3000, true);
  const std::int64_t t0 = 5'000'000;
  for (int j = 0; j < 10; ++j) {
    sync.add_fix(fix_us(t0, j), 1500);  // the device reports 1.5 ms from measurement to frame
  }
  const std::int64_t last = fix_us(t0, 9);
  const std::int64_t grid_ns = last * 1000 + kLoop12HzNs;  // nearest: fix 10 or 11
  const std::int64_t off = sync.offset_ns(grid_ns, kLoop12HzNs, last * 1000 + 500'000);
  const std::int64_t wake_us = (grid_ns + off) / 1000;
  // Fix 11 (last + 2P = 125 ms) is 41.7 ms from the grid point, fix 10 (62.5 ms) 20.8 ms.
  CHECK(wake_us == fix_us(t0, 10) + 1500 - FixSync::kLeadUs);
  CHECK(sync.await_until_ns() == (fix_us(t0, 10) + 1500 + 3000) * 1000);
  // The fix awaited is measured after half a period before fix 10: fix 9 does not count.
  CHECK(sync.awaited_fix_after_us() > fix_us(t0, 9));
  CHECK(sync.awaited_fix_after_us() < fix_us(t0, 10));
}

TEST_CASE(
    "Lost fixes keep the lock - a clock step, a silent stream or a slow stream return the "
    "ticks to the grid") {
  const std::int64_t t0 = 2'000'000;
  SECTION("two fixes lost in a row: the interval is 3P and still tells the period") {
    FixSync sync(2000, false);
    for (int j = 0; j < 8; ++j) {
      sync.add_fix(fix_us(t0, j), 0);
    }
    sync.add_fix(fix_us(t0, 11), 0);
    CHECK(sync.locked(fix_us(t0, 11)));
    CHECK(sync.period_us() == Approx(kFixPeriodUs).epsilon(1e-6));
    CHECK(sync.relocks() == 0);
  }
  SECTION("a step of the mapped time (device restart) starts the estimate again") {
    FixSync sync(2000, false);
    for (int j = 0; j < 8; ++j) {
      sync.add_fix(fix_us(t0, j), 0);
    }
    sync.add_fix(fix_us(t0, 7) - 400'000, 0);  // backwards
    CHECK_FALSE(sync.locked(fix_us(t0, 7)));
    CHECK(sync.relocks() == 1);
    CHECK(sync.offset_ns(fix_us(t0, 9) * 1000, kLoop12HzNs, fix_us(t0, 8) * 1000) == 0);
    CHECK_FALSE(sync.placed());
  }
  SECTION("no fix for three periods: not locked, offset 0") {
    FixSync sync(2000, false);
    for (int j = 0; j < 8; ++j) {
      sync.add_fix(fix_us(t0, j), 0);
    }
    const std::int64_t silent = fix_us(t0, 7) + 3 * kFixPeriodUs + 1;
    CHECK_FALSE(sync.locked(silent));
    CHECK(sync.offset_ns(silent * 1000 + kLoop12HzNs, kLoop12HzNs, silent * 1000) == 0);
  }
  SECTION("a stream slower than the loop: ticks would share a fix, so the grid") {
    FixSync sync(2000, false);
    for (int j = 0; j < 8; ++j) {
      sync.add_fix(t0 + j * 100'000, 0);  // 10 Hz under a 12 Hz loop
    }
    REQUIRE(sync.locked(t0 + 700'000));
    CHECK(sync.offset_ns((t0 + 750'000) * 1000, kLoop12HzNs, (t0 + 710'000) * 1000) == 0);
  }
  CHECK_THROWS_AS(FixSync(-1, false), std::invalid_argument);
  CHECK_THROWS_AS(FixSync(50'001, false), std::invalid_argument);
}

namespace {

class PlacerClock final : public MonotonicClock {
 public:
  std::int64_t now_ns() const override { return now; }
  void sleep_until_ns(std::int64_t deadline_ns) override { now = std::max(now, deadline_ns); }
  std::int64_t now = 0;
};

class ConstantPlacer final : public TickPlacer {
 public:
  std::int64_t offset_ns(std::int64_t, std::int64_t, std::int64_t) noexcept override {
    return offset;
  }
  std::int64_t offset = 0;
};

}  // namespace

TEST_CASE(
    "Placed ticks: lateness from the placed time, index and overruns from the grid, the "
    "offset clamped below half a period") {
  PlacerClock clock;
  clock.now = 1'000'000'000;
  LoopTimer timer(clock, 10'000'000);
  const Tick t0 = timer.start();
  ConstantPlacer placer;
  placer.offset = 3'000'000;
  clock.now += 1'000'000;
  Tick t = timer.wait_next(&placer);
  CHECK(t.wake_ns == t0.wake_ns + 13'000'000);
  CHECK(t.deadline_ns == t.wake_ns);
  CHECK(t.lateness_ns == 0);
  CHECK(t.index == 1);
  placer.offset = -4'000'000;  // earlier than the next grid point
  clock.now += 1'000'000;
  t = timer.wait_next(&placer);
  CHECK(t.wake_ns == t0.wake_ns + 16'000'000);
  CHECK(t.index == 2);
  CHECK(timer.health().overruns == 0);
  placer.offset = 9'000'000;  // clamped to half a period less 1 ns
  t = timer.wait_next(&placer);
  CHECK(t.wake_ns == t0.wake_ns + 30'000'000 + 5'000'000 - 1);
  CHECK(t.index == 3);
  // A placed time already past starts the tick at once (not an overrun: the grid point is not).
  placer.offset = -4'000'000;
  clock.now = t0.wake_ns + 37'000'000;
  t = timer.wait_next(&placer);
  CHECK(t.wake_ns == t0.wake_ns + 37'000'000);
  CHECK(t.index == 4);
  CHECK(timer.health().overruns == 0);
}
