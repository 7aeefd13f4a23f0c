// Device clock → host clock for Marvelmind samples.
//
// The hedgehog stamps samples on its own clock (time since wake-up, or Unix time with an
// unknown offset; marvelmind.md §3 in docs). The host receive time is the device time plus a
// latency that is never negative, so the smallest (receive − device) seen is the best offset;
// it may creep up slowly (crystal drift: at most kCreepUsPerSample per sample, 100 ppm at
// 100 Hz) and is re-anchored at once when the device clock steps:
//   - backwards (device time below the previous sample's: a restart, a re-synchronised beacon
//     map, a wrapped counter): the samples arrive in order over the serial line, so a decrease
//     can only be a step, and the creep alone would need ~28 h per second of step;
//   - forwards by more than kMaxForwardStepUs beyond the host time that passed (a large step
//     the minimum rule would also take, but counted as a step);
//   - or when the latency has been above the offset by more than kStepBoundUs for kStepSamples
//     samples in a row (a backward step hidden by a gap in the stream), to the smallest
//     candidate of that run.
// Real-time safe: no allocation.
#pragma once

#include <cstdint>

namespace adpilot::runtime {

class DeviceClockMap {
 public:
  static constexpr std::int64_t kCreepUsPerSample = 10;
  static constexpr std::int64_t kStepBoundUs = 100'000;         // latency spikes stay below
  static constexpr int kStepSamples = 3;                        // in a row above the bound
  static constexpr std::int64_t kMaxForwardStepUs = 2'000'000;  // beyond the host time passed

  // Host time (same clock as receive_us) of a sample stamped device_us that arrived at
  // receive_us. device_us == 0 (no time stamp) maps to receive_us.
  std::int64_t map(std::int64_t device_us, std::int64_t receive_us) noexcept;

  bool valid() const noexcept { return valid_; }
  std::int64_t offset_us() const noexcept { return offset_us_; }
  std::uint64_t steps() const noexcept { return steps_; }  // re-anchors after the first

 private:
  void anchor(std::int64_t offset_us) noexcept;

  bool valid_ = false;
  std::int64_t offset_us_ = 0;
  std::int64_t last_device_us_ = 0;
  std::int64_t last_receive_us_ = 0;
  int high_run_ = 0;               // samples in a row with latency above kStepBoundUs
  std::int64_t high_run_min_ = 0;  // the smallest candidate offset of that run
  std::uint64_t steps_ = 0;
};

}  // namespace adpilot::runtime
