// The daemon's output stage (output_stage.hpp): PCA9685 bring-up and the per-tick writes.
#include "adpilot/runtime/output_stage.hpp"

#include <algorithm>

#include "adpilot/actuation/driving_type.hpp"
#include "adpilot/math/constants.hpp"

namespace adpilot::runtime {

OutputStage::OutputStage(const DaemonConfig& config, hal::I2cBus& bus)
    : chip_(bus, config.pwm.chip),
      actuation_(config.pwm.actuation),
      steering_channel_(config.devices.steering_channel),
      throttle_channel_(config.devices.throttle_channel),
      failure_limit_(config.safety.i2c_failure_limit) {}

bool OutputStage::bring_up(MonotonicClock& clock, std::int64_t timeout_us, std::string* reason) {
  const std::int64_t start = clock.now_ns();
  while (!chip_.ready()) {
    const std::int64_t now = clock.now_ns();
    if (now - start > timeout_us * 1000) {
      if (reason != nullptr) {
        *reason = std::string("PCA9685 did not come up within ") +
                  std::to_string(timeout_us / 1000) + " ms (state " +
                  drivers::to_string(chip_.state()) + ", I2C errors " +
                  std::to_string(chip_.counters().bus_errors.total) + ", last errno " +
                  std::to_string(chip_.counters().bus_errors.last_error_number) +
                  "): check the bus, the address and the board's power";
      }
      return false;
    }
    chip_.step(now / 1000);
    clock.sleep_until_ns(clock.now_ns() + 1'000'000);
  }
  write(actuation::Actuator::neutral_output(actuation_));
  return true;
}

WriteStatus OutputStage::write(const actuation::ActuatorOutput& out) noexcept {
  WriteStatus status;
  if (!chip_.ready()) {
    ++failure_streak_;  // a tick without a write counts towards the I2C fault
    return status;
  }
  const int steer = steering_channel_;
  const int throttle = throttle_channel_;
  bool ok = true;
  if (throttle == steer + 1 || steer == throttle + 1) {
    // Adjacent channels: one block, so both pulses latch at the same STOP (§7.3.2).
    const int first = std::min(steer, throttle);
    const double pulses[2] = {first == steer ? out.steering_pulse_us : out.throttle_pulse_us,
                              first == steer ? out.throttle_pulse_us : out.steering_pulse_us};
    ok = chip_.set_pulses_us(first, pulses, 2).ok();
  } else {
    ok = chip_.set_pulse_us(steer, out.steering_pulse_us).ok() &&
         chip_.set_pulse_us(throttle, out.throttle_pulse_us).ok();
  }
  ++counters_.pwm_writes;
  if (!ok) {
    ++counters_.pwm_write_failures;
    ++failure_streak_;
    return status;
  }
  failure_streak_ = 0;
  // What the chip emits is a whole number of counts (§7.3.3): the servo sees that pulse.
  const std::uint16_t counts = chip_.counts_for_pulse_us(out.steering_pulse_us);
  const double pulse =
      drivers::pca9685::counts_to_pulse_us(counts, chip_.prescale(), chip_.oscillator_hz());
  const double servo = actuation::steering_servo_deg_from_pulse(actuation_.steering, pulse);
  status.ok = true;
  status.applied_steering_rad = actuation::steering_deg_from_servo_deg(servo) * math::kDegToRad;
  return status;
}

bool OutputStage::faulted() const noexcept {
  return failure_streak_ >= failure_limit_ || chip_.state() == drivers::Pca9685State::kLost;
}

}  // namespace adpilot::runtime
