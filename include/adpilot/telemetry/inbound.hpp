// The inbound half of telemetry. The telemetry thread decodes each message on a subscribed
// input channel into a fixed-size ring (one per channel, kRingCapacity deep; a full ring drops
// the new message and counts it). The real-time loop drains the rings in bounded batches; each
// drained message is validated (validate.hpp) against the loop's own clock, and only accepted
// messages reach the caller. Every rejection is counted by reason.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>

#include "adpilot/telemetry/config.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/spsc.hpp"
#include "adpilot/telemetry/validate.hpp"

namespace lcm {
class LCM;
}

namespace adpilot::telemetry {

struct InputStats {
  std::uint64_t received = 0;                          // decoded and queued by the telemetry thread
  std::uint64_t accepted = 0;                          // passed validation and handed to the loop
  std::array<std::uint64_t, kRejectCount> rejected{};  // by Reject reason (kNone unused)
  std::uint64_t rejected_total() const noexcept;
};

class Inbound {
 public:
  static constexpr std::size_t kRingCapacity = 32;

  // Setup. Throws std::invalid_argument on an invalid configuration.
  explicit Inbound(const TelemetryConfig& config);
  ~Inbound();
  Inbound(const Inbound&) = delete;
  Inbound& operator=(const Inbound&) = delete;

  // Setup, on the thread that will call lcm.handle(): subscribes every input channel. The first
  // subscribe on udpm can block for up to 10 s (LCM's self-test), so never from the loop.
  void subscribe(lcm::LCM& lcm);
  void unsubscribe(lcm::LCM& lcm);

  // Real-time safe (no allocation, lock or system call); one consumer thread per channel.
  // Takes up to `max` messages of type T received since the last call (oldest first), validates
  // each at `now_us` (µs since the UNIX epoch) and copies the accepted ones to out[0..n).
  // Returns n. At most kRingCapacity messages are examined per call, accepted or not.
  template <class T>
  std::size_t drain(std::int64_t now_us, T* out, std::size_t max) noexcept;

  // Any thread.
  InputStats stats(Input channel) const noexcept;
  std::uint64_t rejected_total() const noexcept;
  const std::string& channel_name(Input channel) const;
  const InboundLimits& limits() const noexcept { return limits_; }

 private:
  struct Counters {
    std::atomic<std::uint64_t> received{0};
    std::atomic<std::uint64_t> accepted{0};
    std::array<std::atomic<std::uint64_t>, kRejectCount> rejected{};
  };

  template <class T>
  struct Lane {
    using Message = T;
    SpscRing<T, kRingCapacity> ring;
    std::string channel;
    Counters counters;
  };

  using Lanes = std::tuple<Lane<adpilot::neighbours_t>, Lane<adpilot::operator_command_t>,
                           Lane<adpilot::depth_t>, Lane<adpilot::leader_t>>;

  template <class T>
  Lane<T>& lane() noexcept {
    return std::get<index(InputOf<T>::value)>(lanes_);
  }

  struct Receivers;  // the LCM handler objects (inbound.cpp)
  friend struct Receivers;

  InboundLimits limits_;
  Lanes lanes_;
  std::array<const Counters*, kInputCount> counters_{};  // by index(Input)
  std::array<const std::string*, kInputCount> names_{};
  std::unique_ptr<Receivers> receivers_;
};

template <class T>
std::size_t Inbound::drain(std::int64_t now_us, T* out, std::size_t max) noexcept {
  Lane<T>& l = lane<T>();
  std::size_t accepted = 0;
  for (std::size_t examined = 0; accepted < max && examined < kRingCapacity; ++examined) {
    if (!l.ring.pop(out[accepted])) {
      break;
    }
    const Reject reason = validate(out[accepted], limits_, now_us);
    if (reason == Reject::kNone) {
      ++accepted;
      l.counters.accepted.fetch_add(1, std::memory_order_relaxed);
    } else {
      l.counters.rejected[static_cast<std::size_t>(reason)].fetch_add(1, std::memory_order_relaxed);
    }
  }
  return accepted;
}

}  // namespace adpilot::telemetry
