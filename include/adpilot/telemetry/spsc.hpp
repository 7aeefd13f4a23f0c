// Lock-free single-producer / single-consumer exchanges between the real-time loop and the
// telemetry thread. Both are fixed-size (no allocation after construction), wait-free on both
// sides, and hold trivially copyable values only.
//   LatestSlot<T>   one value, newest wins (a triple buffer): outbound telemetry.
//   SpscRing<T, N>  a FIFO of N values, a full ring refuses new ones: inbound messages.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace adpilot::telemetry {

// Triple buffer. The producer always has a free buffer to write into, the consumer always has a
// stable one to read from; they swap through one atomic index. Real-time safe on both sides.
template <class T>
class LatestSlot {
  static_assert(std::is_trivially_copyable_v<T>, "LatestSlot holds plain data only");

 public:
  // Producer. Copies `value` in; returns true when it replaced a value the consumer never took
  // (that older value is lost: the caller counts it as a drop).
  bool write(const T& value) noexcept {
    buffers_[back_] = value;
    const std::uint8_t previous =
        middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = previous & kIndex;
    return (previous & kFresh) != 0;
  }

  // Consumer. The newest value not yet taken, or nullptr. The pointer stays valid until the
  // consumer's next take().
  const T* take() noexcept {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) {
      return nullptr;
    }
    const std::uint8_t previous = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = previous & kIndex;
    return &buffers_[front_];
  }

  // Either side: whether a value is waiting for the consumer.
  bool pending() const noexcept { return (middle_.load(std::memory_order_acquire) & kFresh) != 0; }

 private:
  static constexpr std::uint8_t kIndex = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;

  std::array<T, 3> buffers_{};
  std::atomic<std::uint8_t> middle_{1};
  std::uint8_t back_ = 0;   // producer-owned index
  std::uint8_t front_ = 2;  // consumer-owned index
};

// Bounded FIFO. N must be a power of two.
template <class T, std::size_t N>
class SpscRing {
  static_assert(std::is_trivially_copyable_v<T>, "SpscRing holds plain data only");
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");

 public:
  static constexpr std::size_t kCapacity = N;

  // Producer. False (and nothing stored) when the ring is full.
  bool push(const T& value) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) == N) {
      return false;
    }
    items_[head & (N - 1)] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer. False when empty.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) {
      return false;
    }
    out = items_[tail & (N - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  std::size_t size() const noexcept {
    const std::size_t tail = tail_.load(std::memory_order_acquire);  // tail first: never > head
    return head_.load(std::memory_order_acquire) - tail;
  }

 private:
  std::array<T, N> items_{};
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

}  // namespace adpilot::telemetry
