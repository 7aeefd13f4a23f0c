// Helpers for the telemetry tests: wall-clock µs, unique udpm URLs, and a thread-safe collector
// of decoded messages that tests wait on with a timeout (never a sleep).
#pragma once

#include <unistd.h>

#include <lcm/lcm.h>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <lcm/lcm-cpp.hpp>
#include <mutex>
#include <string>
#include <vector>

namespace adpilot::test {

// Subscribes obj->Method(rbuf) through LCM's C API. (LCM 1.3.1's member-function subscribe()
// calls a null handler when built with GCC's -fsanitize=vptr; see src/telemetry/inbound.cpp.)
template <class C, void (C::*Method)(const lcm_recv_buf_t*)>
lcm_subscription_t* subscribe(lcm::LCM& lcm, const std::string& channel, C* obj) {
  return lcm_subscribe(
      lcm.getUnderlyingLCM(), channel.c_str(),
      [](const lcm_recv_buf_t* rbuf, const char*, void* self) {
        (static_cast<C*>(self)->*Method)(rbuf);
      },
      obj);
}

inline std::int64_t wall_utime_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The default group on a port of this process's own, so parallel tests never hear each other.
inline std::string unique_udpm_url(int salt) {
  const int port = 20000 + static_cast<int>((::getpid() * 7 + salt) % 20000);
  return "udpm://239.255.76.67:" + std::to_string(port) + "?ttl=0";
}

// Subscribes to one channel and keeps every decoded message. The handler runs on whichever
// thread calls handle(); the test thread waits on the condition variable.
template <class T>
class Collector {
 public:
  Collector(lcm::LCM& lcm, const std::string& channel) {
    subscribe<Collector, &Collector::on_message>(lcm, channel, this);
  }

  bool wait_for_count(std::size_t n, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return messages_.size() >= n; });
  }
  template <class Pred>
  bool wait_until(Pred pred, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return pred(messages_); });
  }
  std::vector<T> messages() {
    std::lock_guard<std::mutex> lock(mutex_);
    return messages_;
  }
  std::size_t undecodable() {
    std::lock_guard<std::mutex> lock(mutex_);
    return undecodable_;
  }

 private:
  void on_message(const lcm_recv_buf_t* rbuf) {
    T m{};
    std::lock_guard<std::mutex> lock(mutex_);
    if (m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
      ++undecodable_;
    } else {
      messages_.push_back(m);
    }
    cv_.notify_all();
  }

  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<T> messages_;
  std::size_t undecodable_ = 0;
};

// A barrier through an LCM instance's queue: pass() publishes a fence message and waits until
// the thread that handles this instance has dispatched it, and so everything published before
// it on a FIFO provider (memq). Subscribe before that thread starts.
class Fence {
 public:
  explicit Fence(lcm::LCM& lcm) : lcm_(lcm) {
    subscribe<Fence, &Fence::on>(lcm, "TEST_FENCE", this);
  }

  bool pass(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    const std::int64_t id = ++sent_;
    lock.unlock();
    lcm_.publish("TEST_FENCE", &id, sizeof id);
    lock.lock();
    return cv_.wait_for(lock, timeout, [&] { return seen_ >= id; });
  }

 private:
  void on(const lcm_recv_buf_t* rbuf) {
    std::int64_t id = 0;
    if (rbuf->data_size == sizeof id) {
      std::memcpy(&id, rbuf->data, sizeof id);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    seen_ = id > seen_ ? id : seen_;
    cv_.notify_all();
  }

  lcm::LCM& lcm_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::int64_t sent_ = 0;
  std::int64_t seen_ = 0;
};

}  // namespace adpilot::test
