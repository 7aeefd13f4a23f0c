// What the daemon runs against (Cheetah's HardwareBridge / SimulationBridge):
// a clock, the Marvelmind byte stream, the PCA9685's I2C bus and optionally a joystick. The
// daemon never knows whether it drives the car, the simulator or a test; it only asks a bridge.
//
// The car's bridge (hardware_bridge.hpp) is CLOCK_MONOTONIC + SerialPort + LinuxI2cBus +
// JoystickDevice. The simulator's (sim/bridge.hpp) is a simulated clock whose sleep advances the
// simulated car, a SerialPort on a pseudo-terminal fed with real Marvelmind frames, and the mock
// PCA9685 whose latched pulses steer and drive the simulated car.
#pragma once

#include <cstdint>

#include "adpilot/hal/byte_stream.hpp"
#include "adpilot/hal/i2c_bus.hpp"
#include "adpilot/hal/joystick.hpp"
#include "adpilot/runtime/loop_timer.hpp"

namespace adpilot::runtime {

class Bridge {
 public:
  virtual ~Bridge() = default;

  // The loop's time source (the LoopTimer sleeps on it). RT-safe.
  virtual MonotonicClock& clock() = 0;
  // µs since the UNIX epoch for a monotonic time: the loop's own epoch timeline, for telemetry
  // utimes and the ages of stored inputs. The car uses the offset between CLOCK_REALTIME and
  // CLOCK_MONOTONIC taken at start, so this timeline never steps; the simulator its own epoch.
  // RT-safe.
  virtual std::int64_t epoch_us(std::int64_t monotonic_ns) const = 0;
  // The host's wall clock (CLOCK_REALTIME) at a monotonic time, with the offset taken now: the
  // clock inbound senders stamp utime with, which can step (NTP, an operator). Inbound freshness
  // is judged on it, then utimes are moved onto epoch_us(). Default: no step.
  // RT-safe.
  virtual std::int64_t wall_us(std::int64_t monotonic_ns) const { return epoch_us(monotonic_ns); }
  // Marvelmind bytes (read with timeout 0 from the loop). RT-safe.
  virtual hal::ByteStream& serial() = 0;
  // Whether serial().read's timeout really waits for bytes on clock()'s time (the car's port,
  // the bench's pseudo-terminal, the simulator's in simulated time): a fix-synchronous tick then
  // waits for its fix to arrive. False by default (a test's scripted stream): the tick is placed
  // after the fix's expected arrival instead.
  virtual bool serial_waits() const { return false; }
  // The PCA9685's bus. RT-safe transfers.
  virtual hal::I2cBus& i2c() = 0;
  // I2C transfer attempts that failed and were retried inside the bus (health telemetry).
  virtual std::uint64_t i2c_retries() const { return 0; }
  // The joystick's current state after draining its events, or nullptr when there is none.
  // RT-safe.
  virtual const hal::JoystickState* poll_joystick() { return nullptr; }
};

}  // namespace adpilot::runtime
