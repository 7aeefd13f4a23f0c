// drivers::Pca9685: bring-up state machine, channel block writes and the reset watchdog.
#include "adpilot/drivers/pca9685.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace adpilot::drivers {

using pca9685::address_of;
using pca9685::Register;

void Pca9685Config::validate() const {
  if (!std::isfinite(oscillator_hz) || oscillator_hz < 20e6 || oscillator_hz > 30e6) {
    throw std::invalid_argument(
        "PCA9685 oscillator_hz must be a calibrated internal-oscillator value within 20-30 MHz "
        "(nominal 25e6), got " +
        std::to_string(oscillator_hz));
  }
  if (!std::isfinite(frequency_hz) || !pca9685::prescale_in_range(frequency_hz, oscillator_hz)) {
    throw std::invalid_argument(
        "PCA9685 frequency_hz " + std::to_string(frequency_hz) + " is not reachable: with a " +
        std::to_string(oscillator_hz / 1e6) + " MHz oscillator the prescale range 3..255 gives " +
        std::to_string(pca9685::frequency_from_prescale(255, oscillator_hz)) + " to " +
        std::to_string(pca9685::frequency_from_prescale(3, oscillator_hz)) + " Hz");
  }
  if (oscillator_wait_us < pca9685::kOscillatorStartupUs || oscillator_wait_us > 100000) {
    throw std::invalid_argument(
        "PCA9685 oscillator_wait_us must be 500..100000 (datasheet "
        "§7.3.1: 500 µs oscillator start-up), got " +
        std::to_string(oscillator_wait_us));
  }
  if (health_check_period_us < 1000) {
    throw std::invalid_argument("PCA9685 health_check_period_us must be >= 1000, got " +
                                std::to_string(health_check_period_us));
  }
  if (retry_period_us < 0) {
    throw std::invalid_argument("PCA9685 retry_period_us must be >= 0");
  }
  if (max_consecutive_failures < 1) {
    throw std::invalid_argument("PCA9685 max_consecutive_failures must be >= 1");
  }
}

const char* to_string(Pca9685State state) noexcept {
  switch (state) {
    case Pca9685State::kInit:
      return "init";
    case Pca9685State::kWaitOutputsOff:
      return "wait-outputs-off";
    case Pca9685State::kWaitOscillator:
      return "wait-oscillator";
    case Pca9685State::kRunning:
      return "running";
    case Pca9685State::kLost:
      return "lost";
  }
  return "unknown";
}

Pca9685::Pca9685(hal::I2cBus& bus, const Pca9685Config& config)
    : bus_(bus),
      config_((config.validate(), config)),
      prescale_(pca9685::prescale_for(config.frequency_hz, config.oscillator_hz)) {}

double Pca9685::achieved_frequency_hz() const noexcept {
  return pca9685::frequency_from_prescale(prescale_, config_.oscillator_hz);
}

std::uint16_t Pca9685::counts_for_pulse_us(double pulse_us) const noexcept {
  return pca9685::pulse_us_to_counts(pulse_us, prescale_, config_.oscillator_hz);
}

Pca9685Result Pca9685::step(std::int64_t now_us) noexcept {
  last_now_us_ = now_us;
  switch (state_) {
    case Pca9685State::kInit:
      return begin_bring_up(now_us);
    case Pca9685State::kWaitOutputsOff:
      return now_us >= deadline_us_ ? configure_and_wake(now_us) : Pca9685Result{};
    case Pca9685State::kWaitOscillator:
      return now_us >= deadline_us_ ? finish_bring_up(now_us) : Pca9685Result{};
    case Pca9685State::kRunning:
      return now_us >= deadline_us_ ? health_check(now_us) : Pca9685Result{};
    case Pca9685State::kLost:
      if (now_us >= deadline_us_) {
        return begin_bring_up(now_us);
      }
      return Pca9685Result{Pca9685Error::kNotReady, counters_.bus_errors.last_error_number};
  }
  return Pca9685Result{Pca9685Error::kNotReady, 0};
}

Pca9685Result Pca9685::bus_failure(hal::I2cStatus status, const char* what) noexcept {
  counters_.bus_errors.record(status.error_number);
  last_failure_ = what;
  return Pca9685Result{Pca9685Error::kBus, status.error_number};
}

Pca9685Result Pca9685::bring_up_failed(Pca9685Result result, std::int64_t now_us) noexcept {
  state_ = Pca9685State::kLost;
  deadline_us_ = now_us + config_.retry_period_us;
  return result;
}

Pca9685Result Pca9685::begin_bring_up(std::int64_t now_us) noexcept {
  ++counters_.bring_up_attempts;
  // Probe by reading registers, never with a zero-length write (docs/pca9685.md §3.4).
  std::uint8_t mode1 = 0;
  std::uint8_t old_prescale = 0;
  hal::I2cStatus s = bus_.read_register(address_of(Register::kMode1), mode1);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "probe read of MODE1"), now_us);
  }
  s = bus_.read_register(address_of(Register::kPreScale), old_prescale);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "probe read of PRE_SCALE"), now_us);
  }
  // All outputs off first: the datasheet's orderly shutdown (§7.3.1.1), one byte.
  s = bus_.write_register(address_of(Register::kAllLedOffH), pca9685::kFullBit);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "ALL_LED_OFF_H write"), now_us);
  }
  if ((mode1 & pca9685::mode1::kExtClk) != 0) {
    // EXTCLK is sticky and our counts assume the internal oscillator.
    last_failure_ = "MODE1.EXTCLK is set (sticky): power-cycle the board";
    return bring_up_failed(Pca9685Result{Pca9685Error::kMismatch, 0}, now_us);
  }
  if ((mode1 & pca9685::mode1::kSleep) == 0) {
    // The chip was running (a previous instance): let the full-off take effect for one whole
    // frame before SLEEP, which would otherwise cut a pulse short (ArduPilot PR #19772).
    const double frame_us =
        1e6 / pca9685::frequency_from_prescale(old_prescale, config_.oscillator_hz);
    state_ = Pca9685State::kWaitOutputsOff;
    deadline_us_ = now_us + static_cast<std::int64_t>(std::ceil(frame_us));
    return Pca9685Result{};
  }
  return configure_and_wake(now_us);
}

Pca9685Result Pca9685::configure_and_wake(std::int64_t now_us) noexcept {
  hal::I2cStatus s = bus_.write_register(address_of(Register::kMode2), pca9685::kMode2Value);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "MODE2 write"), now_us);
  }
  // SLEEP|AI with ALLCALL and SUBx cleared, so no other bus traffic at 0x70 reaches the chip.
  s = bus_.write_register(address_of(Register::kMode1), pca9685::kMode1Sleep);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "MODE1 write (sleep)"), now_us);
  }
  // §7.3.5: PRE_SCALE can only be written while SLEEP = 1.
  s = bus_.write_register(address_of(Register::kPreScale), prescale_);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "PRE_SCALE write"), now_us);
  }
  s = bus_.write_register(address_of(Register::kMode1), pca9685::kMode1Awake);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "MODE1 write (wake)"), now_us);
  }
  state_ = Pca9685State::kWaitOscillator;
  deadline_us_ = now_us + config_.oscillator_wait_us;
  return Pca9685Result{};
}

Pca9685Result Pca9685::read_back_matches(bool& matches) noexcept {
  std::uint8_t modes[2] = {0, 0};  // MODE1, MODE2 in one auto-increment read
  std::uint8_t prescale = 0;
  hal::I2cStatus s = bus_.read_registers(address_of(Register::kMode1), modes, 2);
  if (!s.ok()) {
    return bus_failure(s, "read-back of MODE1/MODE2");
  }
  s = bus_.read_register(address_of(Register::kPreScale), prescale);
  if (!s.ok()) {
    return bus_failure(s, "read-back of PRE_SCALE");
  }
  // After a power-on reset these read 0x11 (0x11 again without AI) and 0x1E.
  matches =
      modes[0] == pca9685::kMode1Awake && modes[1] == pca9685::kMode2Value && prescale == prescale_;
  return Pca9685Result{};
}

Pca9685Result Pca9685::finish_bring_up(std::int64_t now_us) noexcept {
  // §7.3.1.1: RESTART only after SLEEP has been 0 for >= 500 µs. The outputs were shut down in
  // order before sleeping, so RESTART normally reads 0 and this write changes nothing; it is
  // kept so a chip that did keep active channels resumes cleanly.
  hal::I2cStatus s = bus_.write_register(address_of(Register::kMode1), pca9685::kMode1Restart);
  if (!s.ok()) {
    return bring_up_failed(bus_failure(s, "MODE1 write (restart)"), now_us);
  }
  bool matches = false;
  const Pca9685Result r = read_back_matches(matches);
  if (!r.ok()) {
    return bring_up_failed(r, now_us);
  }
  if (!matches) {
    ++counters_.verify_failures;
    last_failure_ = "read-back mismatch after bring-up";
    return bring_up_failed(Pca9685Result{Pca9685Error::kMismatch, 0}, now_us);
  }
  state_ = Pca9685State::kRunning;
  ++counters_.bring_ups_completed;
  counters_.consecutive_failures = 0;
  deadline_us_ = now_us + config_.health_check_period_us;
  return Pca9685Result{};
}

Pca9685Result Pca9685::write_failed(Pca9685Result result) noexcept {
  ++counters_.failed_writes;
  ++counters_.consecutive_failures;
  if (state_ == Pca9685State::kRunning &&
      counters_.consecutive_failures >=
          static_cast<std::uint32_t>(config_.max_consecutive_failures)) {
    state_ = Pca9685State::kLost;
    ++counters_.devices_lost;
    deadline_us_ = last_now_us_ + config_.retry_period_us;
  }
  return result;
}

Pca9685Result Pca9685::health_check(std::int64_t now_us) noexcept {
  ++counters_.health_checks;
  deadline_us_ = now_us + config_.health_check_period_us;
  bool matches = false;
  const Pca9685Result r = read_back_matches(matches);
  if (!r.ok()) {
    return write_failed(r);
  }
  counters_.consecutive_failures = 0;
  if (matches) {
    return Pca9685Result{};
  }
  // MODE1 / MODE2 / PRE_SCALE are not what we programmed: the chip was reset (brownout, power
  // cycle) or someone else wrote it. Re-initialise at once; channels stay off until rewritten.
  ++counters_.chip_resets_detected;
  state_ = Pca9685State::kInit;
  const Pca9685Result again = begin_bring_up(now_us);
  last_failure_ = again.ok() ? "read-back mismatch: chip reset, re-initialising" : last_failure_;
  return again.ok() ? Pca9685Result{Pca9685Error::kMismatch, 0} : again;
}

Pca9685Result Pca9685::write_block(int first_channel, const pca9685::ChannelRegisters* regs,
                                   int count) noexcept {
  std::uint8_t data[hal::I2cBus::kMaxBlockBytes];
  for (int i = 0; i < count; ++i) {
    std::memcpy(data + 4 * i, regs[i].data(), 4);
  }
  ++counters_.channel_writes;
  const hal::I2cStatus s = bus_.write_registers(pca9685::led_on_l(first_channel), data,
                                                4 * static_cast<std::size_t>(count));
  if (!s.ok()) {
    return write_failed(bus_failure(s, "LEDn block write"));
  }
  counters_.consecutive_failures = 0;
  return Pca9685Result{};
}

Pca9685Result Pca9685::set_pulses_us(int first_channel, const double* pulses_us,
                                     int count) noexcept {
  if (!ready()) {
    return Pca9685Result{Pca9685Error::kNotReady, 0};
  }
  if (pulses_us == nullptr || count < 1 || first_channel < 0 || first_channel + count > kChannels) {
    return Pca9685Result{Pca9685Error::kInvalidArgument, 0};
  }
  std::array<pca9685::ChannelRegisters, kChannels> regs{};
  for (int i = 0; i < count; ++i) {
    const double p = pulses_us[i];
    if (!std::isfinite(p) || p <= 0.0) {
      return Pca9685Result{Pca9685Error::kInvalidArgument, 0};
    }
    regs[static_cast<std::size_t>(i)] = pca9685::encode_pulse(counts_for_pulse_us(p));
  }
  constexpr int kChannelsPerBlock = static_cast<int>(hal::I2cBus::kMaxBlockBytes / 4);  // 8
  for (int done = 0; done < count; done += kChannelsPerBlock) {
    const int n = count - done < kChannelsPerBlock ? count - done : kChannelsPerBlock;
    const Pca9685Result r = write_block(first_channel + done, regs.data() + done, n);
    if (!r.ok()) {
      return r;
    }
  }
  return Pca9685Result{};
}

Pca9685Result Pca9685::set_pulse_us(int channel, double pulse_us) noexcept {
  return set_pulses_us(channel, &pulse_us, 1);
}

Pca9685Result Pca9685::set_off(int channel) noexcept {
  if (!ready()) {
    return Pca9685Result{Pca9685Error::kNotReady, 0};
  }
  if (channel < 0 || channel >= kChannels) {
    return Pca9685Result{Pca9685Error::kInvalidArgument, 0};
  }
  return write_block(channel, &pca9685::kFullOffRegisters, 1);
}

Pca9685Result Pca9685::all_off() noexcept {
  const hal::I2cStatus s =
      bus_.write_register(address_of(Register::kAllLedOffH), pca9685::kFullBit);
  if (!s.ok()) {
    const Pca9685Result r = bus_failure(s, "ALL_LED_OFF_H write");
    return ready() ? write_failed(r) : r;
  }
  return Pca9685Result{};
}

Pca9685Result Pca9685::read_channel(int channel, Pca9685ChannelReading& reading) noexcept {
  if (!ready()) {
    return Pca9685Result{Pca9685Error::kNotReady, 0};
  }
  if (channel < 0 || channel >= kChannels) {
    return Pca9685Result{Pca9685Error::kInvalidArgument, 0};
  }
  std::uint8_t r[4] = {0, 0, 0, 0};
  const hal::I2cStatus s = bus_.read_registers(pca9685::led_on_l(channel), r, 4);
  if (!s.ok()) {
    return write_failed(bus_failure(s, "LEDn read-back"));
  }
  reading.full_on = (r[1] & pca9685::kFullBit) != 0;
  reading.full_off = (r[3] & pca9685::kFullBit) != 0;
  reading.on_count = static_cast<std::uint16_t>(((r[1] & 0x0F) << 8) | r[0]);
  reading.off_count = static_cast<std::uint16_t>(((r[3] & 0x0F) << 8) | r[2]);
  const int high = (reading.off_count - reading.on_count + pca9685::kCountsPerPeriod) %
                   pca9685::kCountsPerPeriod;
  reading.pulse_us =
      reading.full_off
          ? 0.0
          : (reading.full_on ? 1e6 / achieved_frequency_hz()
                             : pca9685::counts_to_pulse_us(static_cast<std::uint16_t>(high),
                                                           prescale_, config_.oscillator_hz));
  return Pca9685Result{};
}

void bring_up_blocking(Pca9685& chip, const std::function<std::int64_t()>& now_us,
                       const std::function<void(std::int64_t)>& sleep_us, int attempts) {
  int failed = 0;
  for (int i = 0; i < 100000; ++i) {
    const Pca9685State before = chip.state();
    const Pca9685Result r = chip.step(now_us());
    if (chip.ready()) {
      return;
    }
    if (chip.state() == Pca9685State::kLost && before != Pca9685State::kLost) {
      if (++failed >= attempts) {
        std::string what = std::string("PCA9685 bring-up failed at ") + chip.last_failure();
        if (r.error == Pca9685Error::kBus) {
          what += ": " + hal::describe_i2c_error(r.error_number);
        }
        throw std::runtime_error(what);
      }
    }
    sleep_us(200);
  }
  throw std::runtime_error("PCA9685 bring-up did not finish (clock not advancing?)");
}

}  // namespace adpilot::drivers
