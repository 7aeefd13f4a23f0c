// The publisher's non-real-time parts: setup, flushing the slots into LCM, statistics.
#include "adpilot/telemetry/publisher.hpp"
#include "for_each_lane.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <lcm/lcm-cpp.hpp>
#include <stdexcept>
#include <system_error>

namespace adpilot::telemetry {

using detail::for_each_lane;

Publisher::Publisher(const TelemetryConfig& config) {
  if (const std::string e = validate(config); !e.empty()) {
    throw std::invalid_argument(e);
  }
  for_each_lane(lanes_, [&](auto& lane) {
    using Message = typename std::decay_t<decltype(lane)>::Message;
    const std::size_t i = index(OutputOf<Message>::value);
    const auto& out = config.outputs[i];
    counters_[i] = &lane.counters;
    names_[i] = &lane.channel;
    lane.enabled = out.enabled;
    lane.interval_us =
        out.max_rate_hz > 0.0 ? static_cast<std::int64_t>(std::llround(1e6 / out.max_rate_hz)) : 0;
    lane.channel = out.name;
    // Every schema is fixed-size, so any instance gives the encoded size.
    lane.buffer.resize(static_cast<std::size_t>(Message{}.getEncodedSize()));
  });
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    throw std::system_error(errno, std::generic_category(), "telemetry publisher: eventfd");
  }
}

Publisher::~Publisher() {
  if (wake_fd_ >= 0) {
    ::close(wake_fd_);
  }
}

void Publisher::wake() noexcept {
  const std::uint64_t one = 1;
  // Non-blocking; EAGAIN only if the counter is near 2^64, when the thread is awake anyway.
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

void Publisher::clear_wake() noexcept {
  std::uint64_t count = 0;
  [[maybe_unused]] const ssize_t n = ::read(wake_fd_, &count, sizeof count);
}

template <class T>
bool Publisher::flush_one(Lane<T>& lane, lcm::LCM& lcm) {
  const T* message = lane.slot.take();
  if (message == nullptr) {
    return false;
  }
  const int size = message->encode(lane.buffer.data(), 0, static_cast<int>(lane.buffer.size()));
  // The raw publish() reuses our buffer; the typed one would allocate per message.
  if (size < 0 || lcm.publish(lane.channel, lane.buffer.data(), static_cast<unsigned>(size)) != 0) {
    lane.counters.errors.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  lane.counters.sent.fetch_add(1, std::memory_order_relaxed);
  return true;
}

std::size_t Publisher::flush(lcm::LCM& lcm) {
  std::size_t published = 0;
  for_each_lane(lanes_, [&](auto& lane) { published += flush_one(lane, lcm) ? 1 : 0; });
  return published;
}

bool Publisher::pending() const noexcept {
  bool any = false;
  std::apply([&](const auto&... lane) { any = (lane.slot.pending() || ...); }, lanes_);
  return any;
}

const std::string& Publisher::channel_name(Output channel) const {
  return *names_[index(channel)];
}

OutputStats Publisher::stats(Output channel) const noexcept {
  const Counters& c = *counters_[index(channel)];
  OutputStats s;
  s.offered = c.offered.load(std::memory_order_relaxed);
  s.rate_limited = c.rate_limited.load(std::memory_order_relaxed);
  s.dropped = c.dropped.load(std::memory_order_relaxed);
  s.sent = c.sent.load(std::memory_order_relaxed);
  s.errors = c.errors.load(std::memory_order_relaxed);
  return s;
}

std::uint64_t Publisher::dropped_total() const noexcept {
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < kOutputCount; ++i) {
    total += stats(static_cast<Output>(i)).dropped;
  }
  return total;
}

}  // namespace adpilot::telemetry
