// The daemon's output stage: the one call through which a tick's actuator command reaches the
// car, `OutputStage::write(const ActuatorOutput&)` (ros2_control's write()), and the one source of
// the steering angle the car really receives.
//
//   ActuatorOutput (µs) ─▶ PCA9685 counts (docs/pca9685.md §7.3.2) ─▶ LEDn registers over I2C
//                      └─▶ WriteStatus::applied_steering_rad: the pulse those counts emit, back
//                          through the servo calibration (what the learner must see)
//
// The stage owns the PCA9685 driver: bring-up with every output off, then neutral; both channels
// in one block when adjacent, so they latch at the same STOP; the count of failed writes in a row
// that makes the I2C fault. The bridge only supplies the bus.
#pragma once

#include <cstdint>
#include <string>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/hal/i2c_bus.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/loop_timer.hpp"

namespace adpilot::runtime {

struct WriteStatus {
  bool ok = false;  // both pulses went to the chip
  // When ok: the road-wheel angle the written steering pulse commands after the chip's 12-bit
  // quantisation (counts → pulse → servo calibration), rad, + = left.
  double applied_steering_rad = 0.0;
};

struct OutputCounters {
  std::uint64_t pwm_writes = 0, pwm_write_failures = 0;
};

class OutputStage {
 public:
  // Validates the chip's configuration (throws std::invalid_argument). No I/O; the bus must
  // outlive the stage.
  OutputStage(const DaemonConfig& config, hal::I2cBus& bus);
  OutputStage(const OutputStage&) = delete;
  OutputStage& operator=(const OutputStage&) = delete;

  // Steps the chip's bring-up on `clock` (1 ms apart) until it runs, then writes neutral. False,
  // with the reason (state, I2C errors, last errno, advice), when it is not up within
  // `timeout_us`. Start-up only.
  bool bring_up(MonotonicClock& clock, std::int64_t timeout_us, std::string* reason);
  // The driver's bring-up and read-back state machine; every tick. RT-safe.
  void step(std::int64_t now_us) noexcept { chip_.step(now_us); }
  // Writes both pulses. Not ok when the chip is not running or a transfer failed. RT-safe.
  WriteStatus write(const actuation::ActuatorOutput& out) noexcept;

  bool ready() const noexcept { return chip_.ready(); }
  // The I2C fault: safety.i2c_failure_limit failed writes in a row, or the chip lost.
  bool faulted() const noexcept;
  const drivers::Pca9685& chip() const noexcept { return chip_; }
  const OutputCounters& counters() const noexcept { return counters_; }

 private:
  drivers::Pca9685 chip_;
  actuation::ActuationConfig actuation_;
  int steering_channel_;
  int throttle_channel_;
  int failure_limit_;
  int failure_streak_ = 0;
  OutputCounters counters_;
};

}  // namespace adpilot::runtime
