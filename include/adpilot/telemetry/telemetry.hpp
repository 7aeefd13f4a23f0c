// The telemetry thread: owns (or borrows) the lcm::LCM instance and makes every LCM call, so the
// real-time loop never does. It sleeps in poll() on two fds, the publisher's wake-up eventfd and
// LCM's socket, publishes whatever waits in the outbound slots and dispatches inbound messages
// in batches of handle_batch. LCM allows one thread to call handle(); this is that thread.
//
// Lifecycle: construct (validates the config) → start() (creates LCM, subscribes, starts the
// thread; may block for LCM's udpm self-test) → the loop offers and drains → stop() or destroy.
// If LCM cannot start (no multicast route, bad URL), start() says why and the publisher and
// inbound side keep working as sinks: offers are counted as drops, drains return nothing.
// Telemetry loss never stops the control loop.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "adpilot/telemetry/config.hpp"
#include "adpilot/telemetry/inbound.hpp"
#include "adpilot/telemetry/publisher.hpp"

namespace lcm {
class LCM;
}

namespace adpilot::telemetry {

class Telemetry {
 public:
  // Creates its own lcm::LCM(config.url) in start(). Throws std::invalid_argument on an invalid
  // configuration.
  explicit Telemetry(const TelemetryConfig& config);
  // Uses a caller-owned instance (memq:// tests, file:// replay); it must outlive this object,
  // and after start() only this object's thread may call its handle functions.
  Telemetry(const TelemetryConfig& config, lcm::LCM& shared);
  ~Telemetry();
  Telemetry(const Telemetry&) = delete;
  Telemetry& operator=(const Telemetry&) = delete;

  // Setup, not real-time. False with a reason in *error (if given) when LCM is unavailable.
  bool start(std::string* error = nullptr);
  // Stops and joins the thread, unsubscribes. Idempotent.
  void stop();
  bool running() const noexcept { return thread_.joinable(); }

  Publisher& publisher() noexcept { return publisher_; }
  Inbound& inbound() noexcept { return inbound_; }
  const Inbound& inbound() const noexcept { return inbound_; }
  const TelemetryConfig& config() const noexcept { return config_; }

  // Counts of the thread's own work, for health reporting.
  std::uint64_t wakeups() const noexcept { return wakeups_.load(std::memory_order_relaxed); }
  std::uint64_t handle_errors() const noexcept {
    return handle_errors_.load(std::memory_order_relaxed);
  }

 private:
  void run();

  TelemetryConfig config_;
  Publisher publisher_;
  Inbound inbound_;
  std::unique_ptr<lcm::LCM> owned_;
  lcm::LCM* lcm_ = nullptr;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> wakeups_{0};
  std::atomic<std::uint64_t> handle_errors_{0};
};

}  // namespace adpilot::telemetry
