// drivers::Pca9685: the NXP PCA9685 16-channel 12-bit PWM chip on an hal::I2cBus — its register
// map, the datasheet conversions (pure constexpr functions), and a driver that brings the chip up
// as a small non-blocking state machine, writes each channel's four registers in one block, and
// re-initialises it when a periodic read-back shows it was reset. It knows registers, prescale and
// a bus; steering, throttle and neutral values belong to actuation.
// Datasheet: NXP PCA9685 product data sheet Rev. 4; a bare §N.M below is its section number.
// The facts used here, and the sections cited as "docs/pca9685.md §N.M", are in docs/pca9685.md.
#pragma once

#include <array>
#include <cstdint>
#include <functional>

#include "adpilot/hal/i2c_bus.hpp"

namespace adpilot::drivers {

namespace pca9685 {

// Register addresses, datasheet Table 3.
enum class Register : std::uint8_t {
  kMode1 = 0x00,
  kMode2 = 0x01,
  kSubAddress1 = 0x02,
  kSubAddress2 = 0x03,
  kSubAddress3 = 0x04,
  kAllCallAddress = 0x05,
  kLed0OnL = 0x06,  // LEDn_ON_L = 0x06 + 4n, then ON_H, OFF_L, OFF_H
  kAllLedOnL = 0xFA,
  kAllLedOnH = 0xFB,
  kAllLedOffL = 0xFC,
  kAllLedOffH = 0xFD,
  kPreScale = 0xFE,
};
constexpr std::uint8_t address_of(Register r) noexcept {
  return static_cast<std::uint8_t>(r);
}
// First register (LEDn_ON_L) of channel n, 0 <= n < 16.
constexpr std::uint8_t led_on_l(int channel) noexcept {
  return static_cast<std::uint8_t>(0x06 + 4 * channel);
}

// MODE1 bits (§7.3.1).
namespace mode1 {
constexpr std::uint8_t kRestart = 0x80;
constexpr std::uint8_t kExtClk = 0x40;  // sticky: only a power cycle or SWRST clears it
constexpr std::uint8_t kAutoIncrement = 0x20;
constexpr std::uint8_t kSleep = 0x10;
constexpr std::uint8_t kSub1 = 0x08;
constexpr std::uint8_t kSub2 = 0x04;
constexpr std::uint8_t kSub3 = 0x02;
constexpr std::uint8_t kAllCall = 0x01;
}  // namespace mode1
// MODE2 bits (§7.3.2).
namespace mode2 {
constexpr std::uint8_t kInvert = 0x10;
constexpr std::uint8_t kOutputChangeOnAck = 0x08;  // OCH; 0 = outputs change on STOP
constexpr std::uint8_t kOutDrv = 0x04;             // totem-pole (servo signal lines need it)
}  // namespace mode2
// LEDn_ON_H / LEDn_OFF_H bit 4 (§7.3.3): full ON / full OFF; full OFF wins.
constexpr std::uint8_t kFullBit = 0x10;

constexpr int kChannels = 16;
constexpr int kCountsPerPeriod = 4096;  // 12-bit counter
constexpr std::uint16_t kMinCounts = 1;
constexpr std::uint16_t kMaxCounts = 4095;
constexpr std::uint8_t kMinPrescale = 3;    // §7.3.5: the hardware forces >= 3 (1526 Hz at 25 MHz)
constexpr std::uint8_t kMaxPrescale = 255;  // 24 Hz at 25 MHz
constexpr double kNominalOscillatorHz = 25e6;       // internal oscillator; boards measure 23-27 MHz
constexpr std::int64_t kOscillatorStartupUs = 500;  // §7.3.1 note: "500 µs max"

// Register values the driver programs (docs/pca9685.md §7.3).
constexpr std::uint8_t kMode2Value = mode2::kOutDrv;  // totem-pole, not inverted, change on STOP
constexpr std::uint8_t kMode1Sleep = mode1::kSleep | mode1::kAutoIncrement;  // ALLCALL/SUBx off
constexpr std::uint8_t kMode1Awake = mode1::kAutoIncrement;
constexpr std::uint8_t kMode1Restart = mode1::kRestart | mode1::kAutoIncrement;

namespace detail {
// Round half up for x >= 0, constexpr (std::round is not constexpr in C++17). Values beyond
// `ceiling` saturate before the cast so the conversion cannot overflow.
constexpr long round_nonnegative(double x, long ceiling) noexcept {
  if (!(x > 0.0)) {  // also catches NaN
    return 0;
  }
  if (x >= static_cast<double>(ceiling)) {
    return ceiling;
  }
  // x + 0.5 truncated is round-half-up for 0 < x < ceiling <= 2^30 (exact in a double), and
  // std::lround is not constexpr in C++17.
  return static_cast<long>(x + 0.5);  // NOLINT(bugprone-incorrect-roundings)
}
}  // namespace detail

// Datasheet Eq. 1 (§7.3.5): prescale = round(osc_clock / (4096 × update_rate)) − 1, before the
// 3..255 limits. Rounding is to nearest on purpose: it gives the achieved frame rate closest to
// the request (50 Hz at 25 MHz → 121 → 50.03 Hz; ArduPilot's ceil gives 122 → 49.62 Hz). Pulse
// widths do not depend on this choice because counts are computed from the programmed prescale.
// Returns −1 for a non-positive or non-finite input.
constexpr long ideal_prescale(double frequency_hz, double oscillator_hz) noexcept {
  if (!(frequency_hz > 0.0) || !(oscillator_hz > 0.0) || frequency_hz > 1e12) {
    return -1;
  }
  return detail::round_nonnegative(oscillator_hz / (kCountsPerPeriod * frequency_hz), 1L << 30) - 1;
}

// True when the requested frame rate is reachable: 3 <= ideal_prescale <= 255.
constexpr bool prescale_in_range(double frequency_hz, double oscillator_hz) noexcept {
  const long p = ideal_prescale(frequency_hz, oscillator_hz);
  return p >= kMinPrescale && p <= kMaxPrescale;
}

// ideal_prescale clamped to 3..255 (what the chip would end up with anyway).
constexpr std::uint8_t prescale_for(double frequency_hz, double oscillator_hz) noexcept {
  const long p = ideal_prescale(frequency_hz, oscillator_hz);
  return static_cast<std::uint8_t>(p < kMinPrescale ? kMinPrescale
                                                    : (p > kMaxPrescale ? kMaxPrescale : p));
}

// The frame rate a programmed prescale gives: osc / (4096 × (prescale + 1)) (§7.3.5).
constexpr double frequency_from_prescale(std::uint8_t prescale, double oscillator_hz) noexcept {
  return oscillator_hz / (kCountsPerPeriod * (static_cast<double>(prescale) + 1.0));
}

// One counter tick in µs: (prescale + 1) / osc. 4.88 µs at prescale 121, 25 MHz.
constexpr double count_duration_us(std::uint8_t prescale, double oscillator_hz) noexcept {
  return 1e6 * (static_cast<double>(prescale) + 1.0) / oscillator_hz;
}

// Pulse width → OFF count with ON = 0: round(µs × osc / (10⁶ × (prescale + 1))), clamped to
// 1..4095 (docs/pca9685.md §7.4). Uses the programmed prescale, never the nominal frequency.
constexpr std::uint16_t pulse_us_to_counts(double pulse_us, std::uint8_t prescale,
                                           double oscillator_hz) noexcept {
  const long c =
      detail::round_nonnegative(pulse_us / count_duration_us(prescale, oscillator_hz), kMaxCounts);
  return static_cast<std::uint16_t>(c < kMinCounts ? kMinCounts : c);
}

// The inverse: the pulse `counts` ticks last.
constexpr double counts_to_pulse_us(std::uint16_t counts, std::uint8_t prescale,
                                    double oscillator_hz) noexcept {
  return counts * count_duration_us(prescale, oscillator_hz);
}

// Oscillator calibration (docs/pca9685.md §7.4): from the frame rate measured on a scope at a
// known prescale, f_osc = f_measured × 4096 × (prescale + 1).
constexpr double oscillator_from_frequency(double measured_frequency_hz,
                                           std::uint8_t prescale) noexcept {
  return measured_frequency_hz * kCountsPerPeriod * (static_cast<double>(prescale) + 1.0);
}
// ... or from a pulse width measured with a scope or servo tester for a known count:
// f_osc = counts × (prescale + 1) × 10⁶ / measured µs.
constexpr double oscillator_from_pulse(std::uint16_t counts, std::uint8_t prescale,
                                       double measured_pulse_us) noexcept {
  return counts * (static_cast<double>(prescale) + 1.0) * 1e6 / measured_pulse_us;
}

// The four LEDn registers (ON_L, ON_H, OFF_L, OFF_H) for a pulse of `counts` starting at tick 0.
using ChannelRegisters = std::array<std::uint8_t, 4>;
constexpr ChannelRegisters encode_pulse(std::uint16_t counts) noexcept {
  return {0, 0, static_cast<std::uint8_t>(counts & 0xFF),
          static_cast<std::uint8_t>((counts >> 8) & 0x0F)};
}
// A disabled channel: full OFF, never ON = OFF = 0 (§7.3.4 forbids equal ON and OFF counts).
constexpr ChannelRegisters kFullOffRegisters = {0, 0, 0, kFullBit};

}  // namespace pca9685

struct Pca9685Config {
  double frequency_hz = 50.0;  // frame rate; servos and ESCs: 50 Hz (docs/pca9685.md §5.1)
  double oscillator_hz = pca9685::kNominalOscillatorHz;  // calibrated per board
  std::int64_t oscillator_wait_us = 700;                 // after wake, >= 500 µs (§7.3.1)
  std::int64_t health_check_period_us = 200000;          // MODE1/MODE2/PRE_SCALE read-back
  std::int64_t retry_period_us = 500000;  // between bring-up attempts after a failure
  int max_consecutive_failures = 5;       // failed transfers in a row → device lost

  // Throws std::invalid_argument naming the bad field (frequency out of 24..1526 Hz for the
  // oscillator, oscillator outside 20..30 MHz, wait < 500 µs, ...).
  void validate() const;
};

enum class Pca9685State : std::uint8_t {
  kInit,            // bring-up not started
  kWaitOutputsOff,  // found running: full-off written, waiting one frame before SLEEP
  kWaitOscillator,  // woken, waiting >= 500 µs before RESTART and verify
  kRunning,         // verified; channel writes accepted
  kLost,            // a bring-up step or too many writes failed; retried every retry_period_us
};
const char* to_string(Pca9685State state) noexcept;

enum class Pca9685Error : std::uint8_t {
  kNone,
  kNotReady,         // channel write before bring-up completed (or while the device is lost)
  kInvalidArgument,  // bad channel or a non-finite / non-positive pulse
  kBus,              // the transfer failed; error_number holds the errno
  kMismatch,         // read-back differs from what was programmed (a chip reset, EXTCLK set)
};

struct Pca9685Result {
  Pca9685Error error = Pca9685Error::kNone;
  int error_number = 0;  // errno for kBus
  constexpr bool ok() const noexcept { return error == Pca9685Error::kNone; }
};

struct Pca9685Counters {
  std::uint32_t bring_up_attempts = 0;
  std::uint32_t bring_ups_completed = 0;
  std::uint32_t chip_resets_detected = 0;  // running, then read-back showed other registers
  std::uint32_t verify_failures = 0;       // bring-up read-back did not match
  std::uint32_t health_checks = 0;
  std::uint32_t channel_writes = 0;
  std::uint32_t failed_writes = 0;
  std::uint32_t consecutive_failures = 0;
  std::uint32_t devices_lost = 0;
  hal::I2cErrorCounters bus_errors;
};

// One channel as read back from the chip.
struct Pca9685ChannelReading {
  bool full_on = false;
  bool full_off = false;
  std::uint16_t on_count = 0;
  std::uint16_t off_count = 0;
  double pulse_us = 0.0;  // from the counts and the configured oscillator; 0 when full-off
};

class Pca9685 {
 public:
  static constexpr int kChannels = pca9685::kChannels;

  // Validates the configuration (throws std::invalid_argument). Does no I/O; the bus must
  // outlive the driver.
  Pca9685(hal::I2cBus& bus, const Pca9685Config& config);

  // Advances bring-up and the periodic read-back. Never sleeps, never throws, never allocates;
  // at most ~7 transfers per call. Call it every control tick (and more often during bring-up).
  // The sequence (docs/pca9685.md §7.3): probe MODE1 / PRE_SCALE → ALL_LED_OFF_H full-off (all
  // outputs off) → [if the chip was running: wait one frame so SLEEP does not cut a pulse short]
  // → MODE2 = OUTDRV → MODE1 = SLEEP|AI (ALLCALL, SUBx cleared) → PRE_SCALE → MODE1 = AI (wake)
  // → wait oscillator_wait_us → MODE1 = RESTART|AI → read back MODE1/MODE2/PRE_SCALE → running.
  // Every channel is full-off after a (re)initialisation until written again.
  Pca9685Result step(std::int64_t now_us) noexcept;

  Pca9685State state() const noexcept { return state_; }
  bool ready() const noexcept { return state_ == Pca9685State::kRunning; }
  // Completed bring-ups; when it changes the chip was (re)initialised and all channels are off:
  // the output stage must write its safe values again.
  std::uint32_t generation() const noexcept { return counters_.bring_ups_completed; }

  std::uint8_t prescale() const noexcept { return prescale_; }
  double requested_frequency_hz() const noexcept { return config_.frequency_hz; }
  // The frame rate actually programmed (from the prescale and the configured oscillator).
  double achieved_frequency_hz() const noexcept;
  double oscillator_hz() const noexcept { return config_.oscillator_hz; }
  std::uint16_t counts_for_pulse_us(double pulse_us) const noexcept;

  // Channel writes, only while ready(). Each channel's four registers go in one block, so an
  // update latches at the STOP as a whole (§7.3.2, OCH = 0); adjacent channels share a block
  // (≤ 8 channels per transfer). Real-time safe.
  Pca9685Result set_pulse_us(int channel, double pulse_us) noexcept;
  Pca9685Result set_pulses_us(int first_channel, const double* pulses_us, int count) noexcept;
  Pca9685Result set_off(int channel) noexcept;
  // ALL_LED_OFF_H full-off: the datasheet's fastest orderly shutdown of every channel (§7.3.1.1).
  // Allowed in any state; does not put the chip to sleep (that would cut a pulse short).
  Pca9685Result all_off() noexcept;
  // Reads a channel's four registers back (needs ready()).
  Pca9685Result read_channel(int channel, Pca9685ChannelReading& reading) noexcept;

  const Pca9685Counters& counters() const noexcept { return counters_; }
  // What failed last, as a fixed phrase ("MODE2 write", "read-back mismatch", ...); "" if none.
  const char* last_failure() const noexcept { return last_failure_; }

 private:
  Pca9685Result begin_bring_up(std::int64_t now_us) noexcept;
  Pca9685Result configure_and_wake(std::int64_t now_us) noexcept;
  Pca9685Result finish_bring_up(std::int64_t now_us) noexcept;
  Pca9685Result health_check(std::int64_t now_us) noexcept;
  Pca9685Result read_back_matches(bool& matches) noexcept;
  Pca9685Result bus_failure(hal::I2cStatus status, const char* what) noexcept;
  Pca9685Result bring_up_failed(Pca9685Result result, std::int64_t now_us) noexcept;
  Pca9685Result write_failed(Pca9685Result result) noexcept;
  Pca9685Result write_block(int first_channel, const pca9685::ChannelRegisters* regs,
                            int count) noexcept;

  hal::I2cBus& bus_;
  Pca9685Config config_;
  std::uint8_t prescale_;
  Pca9685State state_ = Pca9685State::kInit;
  std::int64_t deadline_us_ = 0;  // end of the current wait / next health check / next retry
  std::int64_t last_now_us_ = 0;
  Pca9685Counters counters_;
  const char* last_failure_ = "";
};

// Setup helper for tools (`adpilot pwm`): steps the driver until it is ready, sleeping through
// `sleep_us` between steps. Throws std::runtime_error naming the failed step and the errno's
// meaning once `attempts` bring-up attempts have failed. Not for the control loop.
void bring_up_blocking(Pca9685& chip, const std::function<std::int64_t()>& now_us,
                       const std::function<void(std::int64_t)>& sleep_us, int attempts = 1);

}  // namespace adpilot::drivers
