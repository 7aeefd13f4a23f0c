// The car's bridge (see hardware_bridge.hpp).
#include "adpilot/runtime/hardware_bridge.hpp"

#include <time.h>

namespace adpilot::runtime {

namespace {

std::int64_t clock_us(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000 + ts.tv_nsec / 1000;
}

}  // namespace

HardwareBridge::HardwareBridge(const DaemonConfig& config) {
  epoch_offset_us_ = clock_us(CLOCK_REALTIME) - clock_us(CLOCK_MONOTONIC);
  hal::linux_::SerialPortConfig serial;
  serial.device_path = config.devices.serial_device;
  serial.baud = config.devices.serial_baud;
  serial_ = std::make_unique<hal::linux_::SerialPort>(serial);
  hal::linux_::LinuxI2cBusConfig i2c;
  i2c.device_path = config.devices.i2c_device;
  i2c.address = config.devices.pca9685_address;
  i2c_ = std::make_unique<hal::linux_::LinuxI2cBus>(i2c);
  if (!config.devices.joystick_device.empty()) {
    hal::linux_::JoystickDeviceConfig js;
    js.device_path = config.devices.joystick_device;
    js.mapping = config.devices.joystick;
    js.require_present = false;  // hot-plug: the pad may be switched on later
    joystick_ = std::make_unique<hal::linux_::JoystickDevice>(js);
  }
}

std::int64_t HardwareBridge::wall_us(std::int64_t monotonic_ns) const {
  // Two vDSO reads, no system call: the CLOCK_REALTIME − CLOCK_MONOTONIC offset as it is now.
  return monotonic_ns / 1000 + (clock_us(CLOCK_REALTIME) - clock_us(CLOCK_MONOTONIC));
}

const hal::JoystickState* HardwareBridge::poll_joystick() {
  return joystick_ ? &joystick_->poll(0) : nullptr;
}

}  // namespace adpilot::runtime
