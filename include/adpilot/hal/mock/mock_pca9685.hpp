// A register-file model of the NXP PCA9685 behind the I2cBus interface, so tests and the bench
// CLI (`adpilot pwm --mock`) check chip state — the pulse each channel emits, the prescale, the
// mode bits — rather than call sequences (ArduPilot SITL SIM_I2CDevice).
//
// Written from the datasheet (Rev. 4, sections cited below), deliberately independent of
// drivers::Pca9685's register constants, so the tests compare two readings of the datasheet.
// Modelled: power-on defaults (Table 4), MODE1 RESTART / EXTCLK (sticky) / AI / SLEEP / ALLCALL
// (§7.3.1), MODE2 read-only bits and OCH (§7.3.2), LEDn and ALL_LED registers with the full-on /
// full-off bits, full-off taking precedence (§7.3.3, §7.3.4), auto-increment and its wrap rule
// (Table 3 note), PRE_SCALE gated by SLEEP and clamped to 3 (§7.3.5), the restart procedure and
// its 500 µs rule (§7.3.1.1), outputs latched at STOP (OCH = 0), NACK of reserved registers.
// Not modelled: EXTCLK input timing, /OE, sub-addresses on the bus, SWRST.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "adpilot/hal/i2c_bus.hpp"

namespace adpilot::hal::mock {

class MockPca9685 final : public I2cBus {
 public:
  static constexpr int kChannels = 16;
  static constexpr double kNominalOscillatorHz = 25e6;

  // What one channel's latched registers make the pin do.
  struct ChannelOutput {
    enum class Kind : std::uint8_t { kOff, kOn, kPulse };
    Kind kind = Kind::kOff;
    std::uint16_t on_count = 0;   // 12-bit tick where the output goes high
    std::uint16_t off_count = 0;  // 12-bit tick where it goes low
    double pulse_us = 0.0;        // high time per period; 0 when off, asleep or paused
  };

  struct Transaction {
    std::uint64_t index = 0;  // 1-based transfer number
    std::int64_t time_us = 0;
    bool read = false;
    std::uint8_t start_register = 0;
    std::uint8_t size = 0;  // data bytes written or read
    std::array<std::uint8_t, kMaxBlockBytes> data{};
    int error_number = 0;  // 0 = acknowledged
  };

  // Datasheet rules a driver broke (each counts occurrences).
  struct Violations {
    std::uint32_t restart_too_early = 0;     // RESTART written < 500 µs after SLEEP cleared
    std::uint32_t prescale_while_awake = 0;  // PRE_SCALE write blocked because SLEEP = 0
    std::uint32_t on_equals_off = 0;         // a channel latched with ON == OFF, no full bits
    std::uint32_t test_mode_write = 0;       // register 0xFF written
    std::uint32_t reserved_access = 0;       // 0x46..0xF9 addressed (NACKed)
  };

  explicit MockPca9685(double oscillator_hz = kNominalOscillatorHz);

  I2cStatus transfer(const std::uint8_t* send, std::size_t send_size, std::uint8_t* recv,
                     std::size_t recv_size) noexcept override;

  // The model's clock (µs, any epoch): the 500 µs oscillator rule is checked against it.
  void set_time_us(std::int64_t now_us) noexcept { now_us_ = now_us; }
  std::int64_t time_us() const noexcept { return now_us_; }

  // --- chip state ---------------------------------------------------------------------------
  // A register as a read over I2C would return it (ALL_LED_* read 0, MODE1 bit 7 = RESTART).
  std::uint8_t register_value(std::uint8_t reg) const noexcept;
  std::uint8_t prescale() const noexcept { return regs_[kPreScale]; }
  bool sleeping() const noexcept { return (regs_[kMode1] & kSleep) != 0; }
  bool auto_increment() const noexcept { return (regs_[kMode1] & kAi) != 0; }
  bool responds_to_allcall() const noexcept { return (regs_[kMode1] & kAllCall) != 0; }
  bool extclk() const noexcept { return (regs_[kMode1] & kExtClk) != 0; }
  bool restart_pending() const noexcept { return restart_pending_; }
  // True once SLEEP has been 0 for at least 500 µs (§7.3.1 note).
  bool oscillator_stable() const noexcept;
  double oscillator_hz() const noexcept { return oscillator_hz_; }
  // Output frame rate from the programmed prescale: f_osc / (4096 (PRE_SCALE + 1)), §7.3.5.
  double frequency_hz() const noexcept;
  // What a scope on channel `ch` shows now (latched state). Channels outside 0..15: off.
  ChannelOutput output(int channel) const noexcept;
  double pulse_us(int channel) const noexcept { return output(channel).pulse_us; }
  // How often a channel's latched output changed (a half-updated pulse shows up as extra changes).
  std::uint32_t output_changes(int channel) const noexcept;

  // --- transaction log and violations --------------------------------------------------------
  const std::vector<Transaction>& log() const noexcept { return log_; }
  void clear_log() noexcept { log_.clear(); }
  // Logging allocates once the reserved capacity is used up; switch it off for allocation tests.
  void set_logging(bool on) noexcept { logging_ = on; }
  std::uint64_t transfer_count() const noexcept { return transfers_; }
  const Violations& violations() const noexcept { return violations_; }

  // --- fault injection -----------------------------------------------------------------------
  // The `nth` transfer from now (1 = the next one) fails with `errno_value` (EREMOTEIO for a
  // NACK, EIO, ETIMEDOUT...). With accepted_bytes = 0 the chip NACKs before taking any data;
  // otherwise it takes that many data bytes first and the STOP latches them (a partial update).
  void fail_transfer(std::uint64_t nth, int errno_value, std::size_t accepted_bytes = 0);
  // Every transfer fails with `errno_value` until clear_faults() (a disconnected board).
  void fail_all(int errno_value) noexcept { fail_all_errno_ = errno_value; }
  void clear_faults() noexcept;
  // A brownout / power cycle: every register back to its power-on value, now.
  void power_on_reset() noexcept;
  // The same, just before the `nth` transfer from now.
  void reset_before_transfer(std::uint64_t nth);

  // Register addresses and MODE bits the model uses (datasheet Table 3, §7.3.1).
  static constexpr std::uint8_t kMode1 = 0x00, kMode2 = 0x01, kLed0 = 0x06, kLastLed = 0x45,
                                kAllLed = 0xFA, kPreScale = 0xFE, kTestMode = 0xFF;
  static constexpr std::uint8_t kRestart = 0x80, kExtClk = 0x40, kAi = 0x20, kSleep = 0x10,
                                kAllCall = 0x01, kOch = 0x08, kFullBit = 0x10;

 private:
  // The steps of transfer().
  int injected_error(std::uint64_t index, std::size_t* accepted);
  int request_error(const std::uint8_t* send, std::size_t send_size, const std::uint8_t* recv,
                    std::size_t recv_size) noexcept;
  void apply_read(std::uint8_t reg, std::uint8_t* recv, std::size_t recv_size,
                  Transaction& t) noexcept;
  void apply_write(std::uint8_t reg, const std::uint8_t* data, std::size_t n) noexcept;

  struct Fault {
    std::uint64_t transfer = 0;
    int errno_value = 0;
    std::size_t accepted_bytes = 0;
    bool reset = false;
  };

  static bool reserved(std::uint8_t reg) noexcept { return reg > kLastLed && reg < kAllLed; }
  static std::uint8_t next_register(std::uint8_t reg) noexcept;
  void write_byte(std::uint8_t reg, std::uint8_t value) noexcept;
  void write_mode1(std::uint8_t value) noexcept;
  void latch(int channel) noexcept;
  void latch_all() noexcept;
  bool any_channel_active() const noexcept;
  void record(const Transaction& t) noexcept;

  double oscillator_hz_;
  std::array<std::uint8_t, 256> regs_{};
  std::array<std::array<std::uint8_t, 4>, kChannels> latched_{};
  std::array<std::uint32_t, kChannels> changes_{};
  bool restart_pending_ = false;  // slept with active channels; outputs paused until RESTART
  bool pwm_written_ = false;      // a LEDn register was written in this transaction
  std::int64_t now_us_ = 0;
  std::int64_t wake_time_us_ = 0;
  std::uint64_t transfers_ = 0;
  std::vector<Transaction> log_;
  bool logging_ = true;
  Violations violations_;
  std::vector<Fault> faults_;
  int fail_all_errno_ = 0;
};

}  // namespace adpilot::hal::mock
