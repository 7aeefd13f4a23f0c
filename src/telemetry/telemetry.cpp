// The telemetry thread: poll() on the publisher's eventfd and LCM's fd, publish, dispatch.
#include "adpilot/telemetry/telemetry.hpp"

#include <poll.h>
#include <pthread.h>

#include <cerrno>
#include <lcm/lcm-cpp.hpp>
#include <stdexcept>

namespace adpilot::telemetry {

namespace {

const TelemetryConfig& checked(const TelemetryConfig& config) {
  if (const std::string e = validate(config); !e.empty()) {
    throw std::invalid_argument(e);
  }
  return config;
}

}  // namespace

Telemetry::Telemetry(const TelemetryConfig& config)
    : config_(checked(config)), publisher_(config_), inbound_(config_) {}

Telemetry::Telemetry(const TelemetryConfig& config, lcm::LCM& shared)
    : config_(checked(config)), publisher_(config_), inbound_(config_), lcm_(&shared) {}

Telemetry::~Telemetry() {
  stop();
}

bool Telemetry::start(std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) {
      *error = why;
    }
    return false;
  };
  if (running()) {
    return true;
  }
  if (lcm_ == nullptr) {
    owned_ = std::make_unique<lcm::LCM>(config_.url);
    if (!owned_->good()) {
      owned_.reset();
      return fail("LCM could not start on '" + config_.url +
                  "' (for udpm: is there a multicast route? e.g. ip route add 224.0.0.0/4 dev lo)");
    }
    lcm_ = owned_.get();
  } else if (!lcm_->good()) {
    return fail("the shared LCM instance is not good()");
  }
  try {
    inbound_.subscribe(*lcm_);
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  // On udpm the first getFileno() starts LCM's receive thread and its self-test (up to 10 s),
  // so do it here. A write-only provider (file://...?mode=w) has no fd: publish only.
  lcm_->getFileno();
  stop_.store(false);
  thread_ = std::thread([this] { run(); });
  return true;
}

void Telemetry::stop() {
  if (!thread_.joinable()) {
    return;
  }
  stop_.store(true);
  publisher_.wake();
  thread_.join();
  inbound_.unsubscribe(*lcm_);
  if (owned_) {
    owned_.reset();
    lcm_ = nullptr;
  }
}

void Telemetry::run() {
  pthread_setname_np(pthread_self(), "adpilot-lcm");
  // poll() skips a negative fd: without an LCM fd this thread only publishes.
  pollfd fds[2] = {{publisher_.wake_fd(), POLLIN, 0}, {lcm_->getFileno(), POLLIN, 0}};
  while (!stop_.load()) {
    const int n = ::poll(fds, 2, -1);
    if (n < 0) {
      if (errno != EINTR) {
        handle_errors_.fetch_add(1, std::memory_order_relaxed);
      }
      continue;
    }
    wakeups_.fetch_add(1, std::memory_order_relaxed);
    if ((fds[0].revents & POLLIN) != 0) {
      publisher_.clear_wake();  // before flush: an offer after this wakes us again
    }
    publisher_.flush(*lcm_);
    if ((fds[1].revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) {
      handle_errors_.fetch_add(1, std::memory_order_relaxed);
      fds[1].fd = -1;  // LCM's fd broke: keep publishing (and dropping) but stop polling it
    }
    if ((fds[1].revents & POLLIN) != 0) {
      // handleTimeout(0) dispatches at most one message; stay bounded so outbound keeps going.
      for (int i = 0; i < config_.handle_batch; ++i) {
        const int handled = lcm_->handleTimeout(0);
        if (handled < 0) {
          handle_errors_.fetch_add(1, std::memory_order_relaxed);
          break;
        }
        if (handled == 0) {
          break;
        }
      }
    }
  }
  publisher_.flush(*lcm_);  // the last offers before stop()
}

}  // namespace adpilot::telemetry
