// Fix-synchronous ticks (runtime.tick_sync: fix).
//
// The Marvelmind stream (16 Hz) and the loop's grid (12 Hz) run on unrelated clocks: on the
// grid the newest fix is anywhere from 0 to a whole fix period old when the PCA9685 is written
// (bench-daemon measured p50 21–37 ms, p99 42–71 ms). FixSync learns the stream's period and
// phase from the fixes' host times and places each tick at the expected arrival of the fix
// nearest to its grid point: the grid keeps the loop's mean rate and its overrun accounting, and
// each tick moves by less than half a loop period. On a port that can wait (the car's, the
// bench's, the simulator's in simulated time: Bridge::serial_waits) the tick wakes kLeadUs before
// the expected arrival and reads
// the port until the fix's frame comes (InputStage::await_fix), at most `margin` after the
// expected arrival: it starts when the fix arrives, and the fix's receive time is the real one
// (the device-clock map takes the least receive − device latency; a tick placed only by the
// expectation would keep whatever bias that map had). On a port that cannot wait (a test's) the
// tick is placed `margin` after the expected arrival.
//
// With a 16 Hz stream and a 12 Hz loop the ticks are then 62.5 or 125 ms apart (P or 2P, the
// fix period P): the controller is given each tick's real interval (dt), the pose filter
// predicts to the tick's time as always, and the raw learning window holds the steering with its
// real times, which the identification uses exactly; Algorithm 2 learns from its transitions of
// exactly t_s (ident/window_learning.hpp, `resampled`).
//
// Not locked — fewer than kLockIntervals consistent fix intervals, no fix for
// kLostPeriods periods, or a stream slower than the loop — the tick stays on its grid point.
// Pure and RT-safe: O(1), no allocation, no system call.
#pragma once

#include <cstdint>

#include "adpilot/runtime/loop_timer.hpp"

namespace adpilot::runtime {

class FixSync final : public TickPlacer {
 public:
  static constexpr int kLockIntervals = 4;   // consistent intervals in a row before it places
  static constexpr double kTolerance = 0.2;  // an interval within ±20 % of n·P is consistent
  static constexpr int kLostPeriods = 3;     // no fix for this many periods: back to the grid
  static constexpr std::int64_t kMinPeriodUs = 1000;     // 1 kHz
  static constexpr std::int64_t kMaxPeriodUs = 2000000;  // 0.5 Hz

  static constexpr std::int64_t kLeadUs = 2000;  // waiting ports: wake this before the arrival

  // margin_us: how long after the fix's expected arrival the tick waits for it at most
  // (`waits`) or runs (serial transfer, USB and scheduling latency); [0, 50 ms].
  FixSync(std::int64_t margin_us, bool waits);

  // A position fix measured at host time fix_us (the device clock mapped onto the host's
  // monotonic clock) whose frame the device sent latency_us after measuring it (its latency
  // field; docs/marvelmind.md §2.10).
  void add_fix(std::int64_t fix_us, std::int64_t latency_us) noexcept;

  // TickPlacer: the offset from the grid point to the expected arrival of the fix nearest to it
  // (less kLeadUs when the port waits, plus the margin when not), |offset| < period/2, and after
  // now; 0 when not locked. Remembers the arrival it placed the tick for.
  std::int64_t offset_ns(std::int64_t grid_ns, std::int64_t period_ns,
                         std::int64_t now_ns) noexcept override;
  // The tick just placed waits for its fix until this host time [ns] (the expected arrival plus
  // the margin); 0 when the tick was not placed or the port does not wait.
  std::int64_t await_until_ns() const noexcept { return await_until_ns_; }
  // The fix it waits for is measured after this host time [µs] (half a period before the
  // expected one): a fix that came after the previous tick's read is not the one awaited.
  std::int64_t awaited_fix_after_us() const noexcept { return awaited_after_us_; }

  bool locked(std::int64_t now_us) const noexcept;
  // The tick just placed was moved to a fix (else it is on its grid point).
  bool placed() const noexcept { return placed_; }
  double period_us() const noexcept { return period_us_; }  // estimated fix period; 0 unknown
  std::uint64_t relocks() const noexcept { return relocks_; }

 private:
  std::int64_t margin_us_;
  bool waits_;
  std::int64_t await_until_ns_ = 0;
  bool placed_ = false;
  std::int64_t awaited_after_us_ = 0;
  bool have_fix_ = false;
  std::int64_t last_fix_us_ = 0;
  std::int64_t last_latency_us_ = 0;
  double period_us_ = 0.0;
  int consistent_ = 0;
  std::uint64_t relocks_ = 0;  // times the estimate was started again (a step, a gap)
};

}  // namespace adpilot::runtime
