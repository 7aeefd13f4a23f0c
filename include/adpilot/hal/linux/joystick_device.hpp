// Linux joystick backend on the js API (/dev/input/jsN, struct js_event): non-blocking reads,
// hot-plug (the node vanishes on unplug; reopened with back-off), and the mapping + deadman of
// hal::JoystickMapper. A FIFO at the configured path is accepted as a fake device that carries
// js_event records (tests, simulation).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "adpilot/hal/joystick.hpp"

namespace adpilot::hal::linux_ {

struct JoystickDeviceConfig {
  std::string device_path = "/dev/input/js0";
  JoystickMapping mapping;
  int reopen_backoff_initial_ms = 200;
  int reopen_backoff_max_ms = 2000;
  // Throw from the constructor when the device cannot be opened (else start disconnected and
  // keep trying: hot-plug).
  bool require_present = true;
  std::int64_t (*now_us)() noexcept = nullptr;  // injected clock; nullptr = CLOCK_MONOTONIC
};

// A sentence for a failed open of a joystick node: names the group (input) for EACCES.
std::string describe_joystick_open_error(const std::string& path, int err);

class JoystickDevice {
 public:
  // Validates the mapping (std::invalid_argument) and opens the device (std::runtime_error with
  // describe_joystick_open_error() text when require_present). Setup only.
  explicit JoystickDevice(JoystickDeviceConfig config);
  ~JoystickDevice();
  JoystickDevice(const JoystickDevice&) = delete;
  JoystickDevice& operator=(const JoystickDevice&) = delete;

  // Drains pending events without blocking, or waits up to timeout_ms for the first one; handles
  // unplug (manual commands stop at once) and, while disconnected, reopen attempts once per
  // back-off interval within the timeout. Never throws, never allocates.
  const JoystickState& poll(int timeout_ms = 0) noexcept;

  const JoystickState& state() const noexcept { return mapper_.state(); }
  bool is_open() const noexcept { return fd_ >= 0; }
  int last_errno() const noexcept { return last_errno_; }
  const char* name() const noexcept { return name_.data(); }  // driver's device name, or ""
  int axes() const noexcept { return axes_; }                 // 0 when unknown (FIFO)
  int buttons() const noexcept { return buttons_; }
  std::uint64_t reopen_attempts() const noexcept { return reopen_attempts_; }

 private:
  int open_device(int* err) noexcept;
  void disconnect(int err) noexcept;
  std::int64_t now() const noexcept;

  JoystickDeviceConfig config_;
  JoystickMapper mapper_;
  int fd_ = -1;
  int last_errno_ = 0;
  int axes_ = 0, buttons_ = 0;
  std::array<char, 128> name_{};
  std::array<std::uint8_t, 8> partial_{};  // a js_event split across reads (FIFOs only)
  std::size_t partial_size_ = 0;
  int backoff_ms_ = 0;
  std::int64_t next_reopen_us_ = 0;
  std::uint64_t reopen_attempts_ = 0;
};

}  // namespace adpilot::hal::linux_
