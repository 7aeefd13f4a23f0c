// The car's bridge: CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME), the Marvelmind serial
// port (raw termios, reopened on unplug), the PCA9685 on Linux i2c-dev, and the joystick (js
// API, hot-plug) when one is configured.
#pragma once

#include <cstdint>
#include <memory>

#include "adpilot/hal/linux/joystick_device.hpp"
#include "adpilot/hal/linux/linux_i2c_bus.hpp"
#include "adpilot/hal/linux/serial_port.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon_config.hpp"

namespace adpilot::runtime {

class HardwareBridge final : public Bridge {
 public:
  // Opens every device; throws std::runtime_error / std::system_error with the device's own
  // advice (group, missing node, busy) when one cannot be opened. Setup only.
  explicit HardwareBridge(const DaemonConfig& config);

  MonotonicClock& clock() override { return clock_; }
  std::int64_t epoch_us(std::int64_t monotonic_ns) const override {
    return epoch_offset_us_ + monotonic_ns / 1000;
  }
  std::int64_t wall_us(std::int64_t monotonic_ns) const override;
  hal::ByteStream& serial() override { return *serial_; }
  bool serial_waits() const override { return true; }
  hal::I2cBus& i2c() override { return *i2c_; }
  std::uint64_t i2c_retries() const override { return i2c_->retries(); }
  const hal::JoystickState* poll_joystick() override;

 private:
  PosixMonotonicClock clock_;
  std::int64_t epoch_offset_us_ = 0;  // CLOCK_REALTIME − CLOCK_MONOTONIC at start
  std::unique_ptr<hal::linux_::SerialPort> serial_;
  std::unique_ptr<hal::linux_::LinuxI2cBus> i2c_;
  std::unique_ptr<hal::linux_::JoystickDevice> joystick_;
};

}  // namespace adpilot::runtime
