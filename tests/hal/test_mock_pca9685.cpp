// MockPca9685 against the datasheet, driven with raw register transfers (no driver involved), so
// the driver tests can trust it as a model of the chip. Truths: datasheet Rev. 4 Table 3/4,
// §7.3.1-§7.3.5, and the power-on dump of a real chip in jetbot#45 (11 04 e2 e4 e8 e0 ... 1e).
#include <catch2/catch.hpp>
#include <cerrno>
#include <cstdint>
#include <vector>

#include "adpilot/hal/mock/mock_pca9685.hpp"

using adpilot::hal::mock::MockPca9685;
using Kind = MockPca9685::ChannelOutput::Kind;

namespace {
std::uint8_t read(MockPca9685& chip, std::uint8_t reg) {
  std::uint8_t v = 0;
  REQUIRE(chip.read_register(reg, v).ok());
  return v;
}
void write(MockPca9685& chip, std::uint8_t reg, std::vector<std::uint8_t> data) {
  REQUIRE(chip.write_registers(reg, data.data(), data.size()).ok());
}
// Asleep with AI, prescale programmed, then awake and settled: a running chip.
void run_at(MockPca9685& chip, std::uint8_t prescale) {
  write(chip, 0x00, {0x30});
  write(chip, 0xFE, {prescale});
  write(chip, 0x00, {0x20});
  chip.set_time_us(chip.time_us() + 600);
}
}  // namespace

TEST_CASE("MockPca9685 powers up with the datasheet defaults", "[hal][mock]") {
  MockPca9685 chip;
  const std::uint8_t expected[6] = {0x11, 0x04, 0xE2, 0xE4, 0xE8, 0xE0};
  for (std::uint8_t r = 0; r < 6; ++r) {
    CHECK(read(chip, r) == expected[r]);
  }
  CHECK(read(chip, 0xFE) == 0x1E);
  for (int ch = 0; ch < 16; ++ch) {
    CHECK(read(chip, static_cast<std::uint8_t>(0x09 + 4 * ch)) == 0x10);  // full OFF
    CHECK(chip.output(ch).kind == Kind::kOff);
    CHECK(chip.pulse_us(ch) == 0.0);
  }
  CHECK(chip.sleeping());
  CHECK(chip.responds_to_allcall());
  CHECK_FALSE(chip.auto_increment());
  CHECK(chip.frequency_hz() == Approx(25e6 / (4096.0 * 31)));  // ≈ 196.9 Hz
}

TEST_CASE("PRE_SCALE is written only while SLEEP = 1 and never below 3", "[hal][mock]") {
  MockPca9685 chip;
  write(chip, 0x00, {0x00});  // wake
  write(chip, 0xFE, {121});
  CHECK(chip.prescale() == 0x1E);  // blocked (§7.3.5)
  CHECK(chip.violations().prescale_while_awake == 1);
  write(chip, 0x00, {0x10});  // sleep
  write(chip, 0xFE, {121});
  CHECK(chip.prescale() == 121);
  write(chip, 0xFE, {1});
  CHECK(chip.prescale() == 3);  // the hardware forces >= 3
}

TEST_CASE("auto-increment: off writes every byte to one register, on wraps 0x45 and 0xFE to MODE1",
          "[hal][mock]") {
  MockPca9685 chip;
  write(chip, 0x06, {1, 2, 3});  // AI = 0 at power-up
  CHECK(read(chip, 0x06) == 3);
  CHECK(read(chip, 0x07) == 0);
  CHECK(read(chip, 0x08) == 0);

  write(chip, 0x00, {0x30});  // SLEEP | AI
  write(chip, 0x44, {0xAA, 0x10, 0x31});
  CHECK(read(chip, 0x44) == 0xAA);
  CHECK(read(chip, 0x45) == 0x10);
  CHECK(chip.register_value(0x00) == 0x31);  // rolled over into MODE1 (ALLCALL set again)

  std::uint8_t three[3] = {};
  REQUIRE(chip.read_registers(0xFD, three, 3).ok());
  CHECK(three[0] == 0);     // ALL_LED_OFF_H reads zero
  CHECK(three[1] == 0x1E);  // PRE_SCALE
  CHECK(three[2] == 0x31);  // 0xFE rolls over to register 0, skipping 0xFF
}

TEST_CASE("MODE1 EXTCLK is sticky, MODE2 and address registers keep their read-only bits",
          "[hal][mock]") {
  MockPca9685 chip;
  write(chip, 0x00, {0x50});  // SLEEP | EXTCLK
  write(chip, 0x00, {0x10});
  CHECK(chip.extclk());
  CHECK(read(chip, 0x00) == 0x50);
  chip.power_on_reset();
  CHECK_FALSE(chip.extclk());

  write(chip, 0x01, {0xFF});
  CHECK(read(chip, 0x01) == 0x1F);  // bits 7:5 reserved
  write(chip, 0x05, {0xE1});
  CHECK(read(chip, 0x05) == 0xE0);  // bit 0 read-only
}

TEST_CASE("a channel's pulse follows from its counts, the prescale and the oscillator",
          "[hal][mock]") {
  MockPca9685 chip(25e6);
  run_at(chip, 121);
  const double tick_us = 122.0 / 25.0;          // (prescale + 1) / f_osc in µs: 4.88
  write(chip, 0x06, {0x00, 0x00, 0x33, 0x01});  // ON 0, OFF 307
  CHECK(chip.output(0).kind == Kind::kPulse);
  CHECK(chip.output(0).off_count == 307);
  CHECK(chip.pulse_us(0) == Approx(307 * tick_us));  // 1498.16 µs
  CHECK(chip.frequency_hz() == Approx(25e6 / (4096.0 * 122)));

  write(chip, 0x0A, {100, 0x00, 0x97, 0x01});  // ch 1: ON 100, OFF 407 → still 307 high
  CHECK(chip.pulse_us(1) == Approx(307 * tick_us));
  write(chip, 0x0E, {0xA0, 0x0F, 0xD3, 0x00});  // ch 2: ON 4000, OFF 211 → wraps, 307 high
  CHECK(chip.pulse_us(2) == Approx(307 * tick_us));

  MockPca9685 fast(27e6);  // the same registers on a faster chip give a shorter pulse
  run_at(fast, 121);
  write(fast, 0x06, {0x00, 0x00, 0x33, 0x01});
  CHECK(fast.pulse_us(0) == Approx(307 * 122.0 / 27.0));
}

TEST_CASE("full ON / full OFF bits, full OFF has precedence, ALL_LED loads every channel",
          "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  write(chip, 0x06, {0x00, 0x10, 0x00, 0x00});  // full ON
  CHECK(chip.output(0).kind == Kind::kOn);
  write(chip, 0x06, {0x00, 0x10, 0x00, 0x10});  // full ON and full OFF
  CHECK(chip.output(0).kind == Kind::kOff);

  write(chip, 0xFA, {0x00, 0x00, 0x33, 0x01});  // ALL_LED = pulse of 307
  for (int ch = 0; ch < 16; ++ch) {
    CHECK(chip.output(ch).off_count == 307);
  }
  CHECK(read(chip, 0xFC) == 0);  // ALL_LED reads zero
  write(chip, 0xFD, {0x10});     // ALL_LED_OFF_H full-off: the orderly shutdown
  for (int ch = 0; ch < 16; ++ch) {
    CHECK(chip.output(ch).kind == Kind::kOff);
  }
}

TEST_CASE("outputs latch at STOP: byte writes expose intermediate pulses, a block write none",
          "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  write(chip, 0x06, {0x00, 0x00, 0x33, 0x01});  // 307
  const auto before = chip.output_changes(0);
  // Going to 0x0FF (255 counts) with single-byte writes: OFF_L first latches 0x1FF = 511 counts.
  write(chip, 0x08, {0xFF});
  CHECK(chip.output(0).off_count == 511);  // a 2.5 ms glitch a servo would follow
  write(chip, 0x09, {0x00});
  CHECK(chip.output(0).off_count == 255);
  CHECK(chip.output_changes(0) == before + 2);
  write(chip, 0x06, {0x00, 0x00, 0x33, 0x01});
  CHECK(chip.output_changes(0) == before + 3);  // one block, one change
}

TEST_CASE("ON == OFF without full bits is flagged and gives no pulse", "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  write(chip, 0x06, {0x00, 0x00, 0x00, 0x00});
  CHECK(chip.violations().on_equals_off == 1);
  CHECK(chip.pulse_us(0) == 0.0);
}

TEST_CASE("restart procedure: sleeping with active channels pauses them, RESTART needs 500 µs",
          "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  write(chip, 0x06, {0x00, 0x00, 0x33, 0x01});
  REQUIRE(chip.pulse_us(0) > 0.0);

  write(chip, 0x00, {0x30});  // sleep with channel 0 active
  CHECK(chip.restart_pending());
  CHECK(read(chip, 0x00) == 0xB0);  // RESTART reads 1
  CHECK(chip.pulse_us(0) == 0.0);

  chip.set_time_us(10000);
  write(chip, 0x00, {0x20});  // wake: still paused until RESTART
  CHECK(chip.pulse_us(0) == 0.0);
  CHECK_FALSE(chip.oscillator_stable());
  chip.set_time_us(10200);
  write(chip, 0x00, {0xA0});  // too early
  CHECK(chip.violations().restart_too_early == 1);

  write(chip, 0x00, {0x30});
  chip.set_time_us(20000);
  write(chip, 0x00, {0x20});
  chip.set_time_us(20500);
  CHECK(chip.oscillator_stable());
  write(chip, 0x00, {0xA0});
  CHECK(chip.violations().restart_too_early == 1);  // no new violation
  CHECK_FALSE(chip.restart_pending());
  CHECK(chip.pulse_us(0) == Approx(307 * 4.88));
  CHECK(read(chip, 0x00) == 0x20);  // RESTART cleared, bit 7 is not stored
}

TEST_CASE("reserved registers are not acknowledged", "[hal][mock]") {
  MockPca9685 chip;
  const std::uint8_t v = 1;
  CHECK(chip.write_registers(0x46, &v, 1).error_number == EREMOTEIO);
  std::uint8_t out = 0;
  CHECK(chip.read_register(0xF9, out).error_number == EREMOTEIO);
  CHECK(chip.violations().reserved_access == 2);
}

TEST_CASE("requests the real bus refuses are refused by the mock too", "[hal][mock]") {
  MockPca9685 chip;
  const std::uint8_t reg = 0x00;
  CHECK(chip.transfer(&reg, 0, nullptr, 0).error_number == EINVAL);  // no zero-length writes
  std::uint8_t big[34] = {};
  CHECK(chip.transfer(big, 34, nullptr, 0).error_number == EMSGSIZE);
  std::uint8_t two[2] = {0x00, 0x01};
  std::uint8_t out = 0;
  CHECK(chip.transfer(two, 2, &out, 1).error_number == EINVAL);  // write + read in one
}

TEST_CASE("fault injection: the n-th transfer fails with the errno and changes nothing",
          "[hal][mock]") {
  MockPca9685 chip;
  chip.fail_transfer(2, EREMOTEIO);
  CHECK(chip.write_register(0x00, 0x30).ok());
  CHECK(chip.write_register(0xFE, 121).error_number == EREMOTEIO);
  CHECK(chip.prescale() == 0x1E);
  CHECK(chip.write_register(0xFE, 121).ok());
  CHECK(chip.prescale() == 121);
  REQUIRE(chip.log().size() == 3);
  CHECK(chip.log()[1].error_number == EREMOTEIO);
  CHECK(chip.log()[1].start_register == 0xFE);
  CHECK(chip.log()[2].error_number == 0);

  chip.fail_all(EIO);
  std::uint8_t out = 0;
  CHECK(chip.read_register(0x00, out).error_number == EIO);
  CHECK(chip.write_register(0x00, 0x20).error_number == EIO);
  chip.clear_faults();
  CHECK(chip.read_register(0x00, out).ok());
  CHECK(out == 0x30);
}

TEST_CASE("fault injection: a NACK part-way through a block latches the bytes taken",
          "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  chip.fail_transfer(1, EREMOTEIO, 3);  // ON_L, ON_H, OFF_L accepted, OFF_H NACKed
  const std::uint8_t regs[4] = {0x00, 0x00, 0x9A, 0x01};
  CHECK(chip.write_registers(0x06, regs, 4).error_number == EREMOTEIO);
  // OFF_H still holds the power-on full-off bit: the half update is latched but masked.
  CHECK(chip.output(0).kind == Kind::kOff);
  CHECK(chip.register_value(0x08) == 0x9A);
  CHECK(chip.write_registers(0x06, regs, 4).ok());  // the whole group again
  CHECK(chip.output(0).off_count == 0x19A);
}

TEST_CASE("chip reset: power-on values return, now or before the n-th transfer", "[hal][mock]") {
  MockPca9685 chip;
  run_at(chip, 121);
  write(chip, 0x06, {0x00, 0x00, 0x33, 0x01});
  chip.reset_before_transfer(2);
  CHECK(read(chip, 0x00) == 0x20);
  CHECK(read(chip, 0x00) == 0x11);  // reset before this read
  CHECK(chip.prescale() == 0x1E);
  CHECK(chip.output(0).kind == Kind::kOff);
  CHECK(chip.sleeping());
}

TEST_CASE("the transaction log holds each transfer's register, data and time", "[hal][mock]") {
  MockPca9685 chip;
  chip.set_time_us(42);
  write(chip, 0x06, {1, 2, 3, 4});
  std::uint8_t two[2] = {};
  REQUIRE(chip.read_registers(0x00, two, 2).ok());
  REQUIRE(chip.log().size() == 2);
  const auto& w = chip.log()[0];
  CHECK_FALSE(w.read);
  CHECK(w.index == 1);
  CHECK(w.time_us == 42);
  CHECK(w.start_register == 0x06);
  CHECK(w.size == 4);
  CHECK(w.data[3] == 4);
  const auto& r = chip.log()[1];
  CHECK(r.read);
  CHECK(r.size == 2);
  CHECK(r.data[0] == 0x11);
  CHECK(chip.transfer_count() == 2);
  chip.clear_log();
  CHECK(chip.log().empty());
}
