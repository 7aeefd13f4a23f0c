// Device clock → host clock (see the header).
#include "adpilot/runtime/device_clock.hpp"

#include <algorithm>

namespace adpilot::runtime {

void DeviceClockMap::anchor(std::int64_t offset_us) noexcept {
  if (valid_) {
    ++steps_;
  }
  valid_ = true;
  offset_us_ = offset_us;
  high_run_ = 0;
}

std::int64_t DeviceClockMap::map(std::int64_t device_us, std::int64_t receive_us) noexcept {
  if (device_us == 0) {
    return receive_us;
  }
  const std::int64_t candidate = receive_us - device_us;
  if (!valid_ || device_us < last_device_us_ ||
      (device_us - last_device_us_) - (receive_us - last_receive_us_) > kMaxForwardStepUs) {
    anchor(candidate);
  } else if (candidate <= offset_us_) {
    offset_us_ = candidate;  // a sample with less latency than any before
    high_run_ = 0;
  } else if (candidate - offset_us_ > kStepBoundUs) {
    high_run_min_ = high_run_ == 0 ? candidate : std::min(high_run_min_, candidate);
    if (++high_run_ >= kStepSamples) {
      anchor(high_run_min_);
    }
  } else {
    offset_us_ += std::min<std::int64_t>(candidate - offset_us_, kCreepUsPerSample);
    high_run_ = 0;
  }
  last_device_us_ = device_us;
  last_receive_us_ = receive_us;
  return device_us + offset_us_;
}

}  // namespace adpilot::runtime
