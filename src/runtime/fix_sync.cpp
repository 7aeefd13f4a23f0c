// Fix-synchronous tick placement (fix_sync.hpp).
#include "adpilot/runtime/fix_sync.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace adpilot::runtime {

FixSync::FixSync(std::int64_t margin_us, bool waits) : margin_us_(margin_us), waits_(waits) {
  if (margin_us < 0 || margin_us > 50000) {
    throw std::invalid_argument("FixSync: margin " + std::to_string(margin_us) +
                                " us is outside [0, 50000]");
  }
}

void FixSync::add_fix(std::int64_t fix_us, std::int64_t latency_us) noexcept {
  const std::int64_t interval = fix_us - last_fix_us_;
  const bool had_fix = have_fix_;
  have_fix_ = true;
  last_fix_us_ = fix_us;
  last_latency_us_ = latency_us > 0 && latency_us < kMaxPeriodUs ? latency_us : 0;
  if (!had_fix) {
    return;
  }
  if (interval < kMinPeriodUs || interval > kMaxPeriodUs) {  // a duplicate, a step, a gap
    if (period_us_ > 0.0) {
      ++relocks_;
    }
    period_us_ = 0.0;
    consistent_ = 0;
    return;
  }
  const double d = static_cast<double>(interval);
  if (period_us_ <= 0.0) {
    period_us_ = d;
    consistent_ = 1;
    return;
  }
  // n fix periods in one interval (n - 1 fixes lost on the way) still tell the period.
  const double n = std::round(d / period_us_);
  if (n >= 1.0 && n <= 8.0 && std::abs(d - n * period_us_) <= kTolerance * period_us_) {
    period_us_ += (d / n - period_us_) / 8.0;  // a slow average: the stream's clock is steady
    if (consistent_ < kLockIntervals) {
      ++consistent_;
    }
  } else {
    ++relocks_;
    period_us_ = d;
    consistent_ = 1;
  }
}

bool FixSync::locked(std::int64_t now_us) const noexcept {
  return have_fix_ && consistent_ >= kLockIntervals && period_us_ > 0.0 &&
         static_cast<double>(now_us - last_fix_us_) <= kLostPeriods * period_us_;
}

std::int64_t FixSync::offset_ns(std::int64_t grid_ns, std::int64_t period_ns,
                                std::int64_t now_ns) noexcept {
  await_until_ns_ = 0;
  placed_ = false;
  if (!locked(now_ns / 1000) || period_us_ * 1000.0 > static_cast<double>(period_ns)) {
    return 0;  // not locked, or a stream slower than the loop: two ticks would share a fix
  }
  const double p_ns = period_us_ * 1000.0;
  // Wake-ups w_j = last fix + j·P + its latency (the expected arrival) - lead or + margin,
  // j >= 1; the one nearest to the grid point, but after now (the tick that just ran has seen
  // every earlier fix).
  const std::int64_t shift_us = waits_ ? -kLeadUs : margin_us_;
  const double first_ns = static_cast<double>((last_fix_us_ + last_latency_us_ + shift_us) * 1000);
  double j = std::round((static_cast<double>(grid_ns) - first_ns) / p_ns);
  j = std::max(j, 1.0);
  while (first_ns + j * p_ns <= static_cast<double>(now_ns)) {
    j += 1.0;
  }
  const double offset = first_ns + j * p_ns - static_cast<double>(grid_ns);
  const double half = 0.5 * static_cast<double>(period_ns);
  if (!(std::abs(offset) < half)) {
    return 0;  // no expected fix within half a period of the grid point
  }
  const auto placed = static_cast<std::int64_t>(std::llround(offset));
  placed_ = true;
  if (waits_) {
    await_until_ns_ = grid_ns + placed + (kLeadUs + margin_us_) * 1000;
    awaited_after_us_ =
        last_fix_us_ + static_cast<std::int64_t>(std::llround((j - 0.5) * period_us_));
  }
  return placed;
}

}  // namespace adpilot::runtime
