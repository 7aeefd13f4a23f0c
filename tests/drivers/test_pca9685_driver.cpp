// drivers::Pca9685 against the MockPca9685 register-file model: bring-up as a non-blocking
// sequence on an injected clock, chip state after channel writes (pulse per channel, prescale,
// mode bits), fault injection (NACK / EIO on every transfer of the bring-up, a chip reset
// detected by read-back), and no allocation in the loop-facing calls.
#include <catch2/catch.hpp>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"

using adpilot::drivers::Pca9685;
using adpilot::drivers::Pca9685Config;
using adpilot::drivers::Pca9685Error;
using adpilot::drivers::Pca9685State;
using adpilot::hal::I2cErrorKind;
using adpilot::hal::mock::MockPca9685;
using Kind = MockPca9685::ChannelOutput::Kind;

namespace {
// One clock for the chip model and the driver.
struct Bench {
  explicit Bench(double chip_oscillator_hz = 25e6, Pca9685Config config = {})
      : chip(chip_oscillator_hz), driver(chip, config) {}
  adpilot::drivers::Pca9685Result step_at(std::int64_t t) {
    now = t;
    chip.set_time_us(t);
    return driver.step(t);
  }
  // Steps every 100 µs until running (or the budget is spent).
  bool run_until_ready(std::int64_t budget_us = 2000000) {
    const std::int64_t end = now + budget_us;
    while (!driver.ready() && now < end) {
      step_at(now + 100);
    }
    return driver.ready();
  }
  MockPca9685 chip;
  Pca9685 driver;
  std::int64_t now = 0;
};

int writes_to(const MockPca9685& chip, std::uint8_t reg) {
  int n = 0;
  for (const auto& t : chip.log()) {
    n += (!t.read && t.error_number == 0 && t.start_register == reg) ? 1 : 0;
  }
  return n;
}
}  // namespace

TEST_CASE("bring-up is a non-blocking sequence paced by the injected clock", "[drivers][pca9685]") {
  Bench b;
  CHECK(b.driver.state() == Pca9685State::kInit);
  CHECK(b.step_at(0).ok());
  CHECK(b.driver.state() == Pca9685State::kWaitOscillator);
  // The chip is configured and awake, outputs off; the driver has not written RESTART yet.
  CHECK(b.chip.prescale() == 121);
  CHECK_FALSE(b.chip.sleeping());
  CHECK(b.chip.register_value(0x00) == 0x20);  // AI, ALLCALL cleared
  CHECK(b.chip.register_value(0x01) == 0x04);  // OUTDRV
  CHECK_FALSE(b.chip.responds_to_allcall());
  CHECK(b.driver.set_pulse_us(0, 1500).error == Pca9685Error::kNotReady);

  CHECK(b.step_at(499).ok());
  CHECK(b.driver.state() == Pca9685State::kWaitOscillator);
  CHECK(b.step_at(700).ok());
  CHECK(b.driver.ready());
  CHECK(b.driver.generation() == 1);
  CHECK(b.chip.register_value(0x00) == 0x20);
  for (int ch = 0; ch < 16; ++ch) {
    CHECK(b.chip.output(ch).kind == Kind::kOff);
  }
  // The datasheet's timing and write rules were kept.
  CHECK(b.chip.violations().restart_too_early == 0);
  CHECK(b.chip.violations().prescale_while_awake == 0);
  CHECK(b.chip.violations().on_equals_off == 0);
  CHECK(b.driver.prescale() == 121);
  CHECK(b.driver.achieved_frequency_hz() == Approx(50.03).margin(0.005));
}

TEST_CASE("bring-up order: outputs off before any mode change, prescale while asleep",
          "[drivers][pca9685]") {
  Bench b;
  b.step_at(0);
  b.step_at(700);
  const auto& log = b.chip.log();
  // Writes in order (reads are the probe and the verify).
  std::vector<std::pair<std::uint8_t, std::uint8_t>> writes;
  for (const auto& t : log) {
    if (!t.read) {
      writes.emplace_back(t.start_register, t.data[0]);
    }
  }
  const std::vector<std::pair<std::uint8_t, std::uint8_t>> expected = {
      {0xFD, 0x10},  // ALL_LED_OFF_H full-off
      {0x01, 0x04},  // MODE2 OUTDRV
      {0x00, 0x30},  // MODE1 SLEEP|AI, ALLCALL cleared
      {0xFE, 121},   // PRE_SCALE
      {0x00, 0x20},  // wake
      {0x00, 0xA0},  // RESTART, after the oscillator wait
  };
  CHECK(writes == expected);
  CHECK(log.back().read);  // ends with the read-back
  CHECK(log.back().start_register == 0xFE);
}

TEST_CASE("a pulse write puts the counts on the chip in one four-register block",
          "[drivers][pca9685]") {
  Bench b;
  REQUIRE(b.run_until_ready());
  b.chip.clear_log();
  REQUIRE(b.driver.set_pulse_us(0, 1500.0).ok());
  REQUIRE(b.chip.log().size() == 1);
  CHECK(b.chip.log()[0].start_register == 0x06);
  CHECK(b.chip.log()[0].size == 4);
  const auto out = b.chip.output(0);
  CHECK(out.kind == Kind::kPulse);
  CHECK(out.on_count == 0);
  CHECK(out.off_count == 307);
  CHECK(b.chip.pulse_us(0) == Approx(307 * 4.88));  // within half a count of 1500
  CHECK(b.chip.output_changes(0) == 1);  // from power-on full-off straight to 307, no glitch
  CHECK(b.chip.output(1).kind == Kind::kOff);

  REQUIRE(b.driver.set_off(0).ok());
  CHECK(b.chip.output(0).kind == Kind::kOff);
  CHECK(b.chip.violations().on_equals_off == 0);
}

TEST_CASE("adjacent channels share blocks of at most eight channels", "[drivers][pca9685]") {
  Bench b;
  REQUIRE(b.run_until_ready());
  double pulses[16];
  for (int i = 0; i < 16; ++i) {
    pulses[i] = 1000.0 + 50.0 * i;
  }
  b.chip.clear_log();
  REQUIRE(b.driver.set_pulses_us(0, pulses, 16).ok());
  REQUIRE(b.chip.log().size() == 2);
  CHECK(b.chip.log()[0].size == 32);
  CHECK(b.chip.log()[1].start_register == 0x06 + 32);
  for (int ch = 0; ch < 16; ++ch) {
    CHECK(std::abs(b.chip.pulse_us(ch) - pulses[ch]) <= 4.88 / 2);
  }
  CHECK(b.driver.set_pulses_us(10, pulses, 7).error == Pca9685Error::kInvalidArgument);
  CHECK(b.driver.set_pulse_us(16, 1500).error == Pca9685Error::kInvalidArgument);
  CHECK(b.driver.set_pulse_us(0, -1.0).error == Pca9685Error::kInvalidArgument);
  CHECK(b.driver.set_pulse_us(0, std::nan("")).error == Pca9685Error::kInvalidArgument);
}

TEST_CASE("the calibrated oscillator makes the emitted pulse match the request",
          "[drivers][pca9685]") {
  // A chip whose oscillator really runs at 26 MHz.
  Pca9685Config uncalibrated;
  Bench off(26e6, uncalibrated);
  REQUIRE(off.run_until_ready());
  REQUIRE(off.driver.set_pulse_us(1, 1500).ok());
  CHECK(off.chip.pulse_us(1) == Approx(1440.6).margin(0.1));  // 4 % short: ESC off neutral
  CHECK(off.chip.frequency_hz() == Approx(52.03).margin(0.01));

  Pca9685Config calibrated;
  calibrated.oscillator_hz = 26e6;
  Bench on(26e6, calibrated);
  REQUIRE(on.run_until_ready());
  CHECK(on.driver.prescale() == 126);
  REQUIRE(on.driver.set_pulse_us(1, 1500).ok());
  CHECK(std::abs(on.chip.pulse_us(1) - 1500.0) <= (127 / 26.0) / 2);  // half a 4.88 µs tick
  CHECK(on.chip.frequency_hz() == Approx(49.98).margin(0.01));
}

TEST_CASE("bring-up of a chip left running waits one frame after full-off before SLEEP",
          "[drivers][pca9685]") {
  Bench first;
  REQUIRE(first.run_until_ready());
  REQUIRE(first.driver.set_pulse_us(0, 1500).ok());

  // A new daemon instance on the same chip (the previous one died).
  Pca9685 second(first.chip, Pca9685Config{});
  first.chip.set_time_us(1000000);
  CHECK(second.step(1000000).ok());
  CHECK(second.state() == Pca9685State::kWaitOutputsOff);
  CHECK(first.chip.output(0).kind == Kind::kOff);  // outputs off at once
  CHECK_FALSE(first.chip.sleeping());              // but not asleep mid-pulse
  CHECK(second.step(1010000).ok());
  CHECK(second.state() == Pca9685State::kWaitOutputsOff);
  first.chip.set_time_us(1020000);
  CHECK(second.step(1020000).ok());  // one 20 ms frame later
  CHECK(second.state() == Pca9685State::kWaitOscillator);
  first.chip.set_time_us(1021000);
  CHECK(second.step(1021000).ok());
  CHECK(second.ready());
  CHECK_FALSE(first.chip.restart_pending());
  CHECK(first.chip.violations().restart_too_early == 0);
}

TEST_CASE("a NACK or EIO on any bring-up transfer: device lost, retried later, then running",
          "[drivers][pca9685]") {
  // A bring-up from power-on is 10 transfers: 2 probe reads, 5 writes, RESTART, 2 verify reads.
  for (int n = 1; n <= 10; ++n) {
    for (const int err : {EREMOTEIO, EIO}) {
      DYNAMIC_SECTION("transfer " << n << " errno " << err) {
        Pca9685Config config;
        config.retry_period_us = 100000;
        Bench b(25e6, config);
        b.chip.fail_transfer(static_cast<std::uint64_t>(n), err);
        auto r = b.step_at(0);
        if (r.ok()) {
          r = b.step_at(700);  // the failure is in the second half
        }
        CHECK(r.error == Pca9685Error::kBus);
        CHECK(r.error_number == err);
        CHECK(b.driver.state() == Pca9685State::kLost);
        CHECK(std::string(b.driver.last_failure()).size() > 0);
        CHECK(b.driver.counters().bus_errors.total == 1);
        // No output is enabled while lost, and nothing is retried before the retry period.
        for (int ch = 0; ch < 16; ++ch) {
          CHECK(b.chip.pulse_us(ch) == 0.0);
        }
        const auto transfers = b.chip.transfer_count();
        CHECK(b.step_at(b.now + 50000).error == Pca9685Error::kNotReady);
        CHECK(b.chip.transfer_count() == transfers);
        b.step_at(b.now + 100000);
        CHECK(b.run_until_ready());
        CHECK(b.driver.counters().bring_up_attempts == 2);
        CHECK(b.chip.prescale() == 121);
        CHECK(b.chip.violations().restart_too_early == 0);
        CHECK(b.chip.violations().prescale_while_awake == 0);
      }
    }
  }
}

TEST_CASE("a chip reset is detected by the read-back and the chip re-initialised",
          "[drivers][pca9685]") {
  Pca9685Config config;
  config.health_check_period_us = 200000;
  Bench b(25e6, config);
  REQUIRE(b.run_until_ready());
  REQUIRE(b.driver.set_pulse_us(0, 1500).ok());
  const std::int64_t ready_at = b.now;

  b.chip.power_on_reset();                   // brownout: POR values, outputs off, 0x1E
  CHECK(b.step_at(ready_at + 100000).ok());  // before the next check: not noticed yet
  const auto r = b.step_at(ready_at + 200000);
  CHECK(r.error == Pca9685Error::kMismatch);
  CHECK(b.driver.counters().chip_resets_detected == 1);
  CHECK(b.driver.state() == Pca9685State::kWaitOscillator);
  CHECK(b.chip.prescale() == 121);  // re-programmed at once
  REQUIRE(b.run_until_ready());
  CHECK(b.driver.generation() == 2);
  CHECK_FALSE(b.chip.responds_to_allcall());
  CHECK(b.chip.output(0).kind == Kind::kOff);  // off until the output stage writes it again
  REQUIRE(b.driver.set_pulse_us(0, 1500).ok());
  CHECK(b.chip.output(0).off_count == 307);

  // A healthy chip passes the periodic check without any write.
  b.chip.clear_log();
  CHECK(b.step_at(b.now + 200000).ok());
  CHECK(writes_to(b.chip, 0x00) == 0);
  CHECK(b.driver.counters().health_checks >= 2);
}

TEST_CASE("a reset in the middle of bring-up fails the verify and is retried",
          "[drivers][pca9685]") {
  Pca9685Config config;
  config.retry_period_us = 0;
  Bench b(25e6, config);
  b.step_at(0);
  b.chip.power_on_reset();  // after the wake, before RESTART
  const auto r = b.step_at(700);
  CHECK(r.error == Pca9685Error::kMismatch);
  CHECK(b.driver.counters().verify_failures == 1);
  CHECK(b.run_until_ready());
}

TEST_CASE("channel write failures are counted by class, too many in a row lose the device",
          "[drivers][pca9685]") {
  Pca9685Config config;
  config.max_consecutive_failures = 5;
  config.retry_period_us = 100000;
  Bench b(25e6, config);
  REQUIRE(b.run_until_ready());
  b.chip.fail_all(EREMOTEIO);
  for (int i = 0; i < 4; ++i) {
    CHECK(b.driver.set_pulse_us(0, 1500).error == Pca9685Error::kBus);
    CHECK(b.driver.ready());
  }
  CHECK(b.driver.set_pulse_us(0, 1500).error_number == EREMOTEIO);
  CHECK(b.driver.state() == Pca9685State::kLost);
  CHECK(b.driver.counters().bus_errors.count(I2cErrorKind::kNack) == 5);
  CHECK(b.driver.counters().devices_lost == 1);
  CHECK(b.driver.set_pulse_us(0, 1500).error == Pca9685Error::kNotReady);

  b.chip.clear_faults();
  b.step_at(b.now + 100000);
  REQUIRE(b.run_until_ready());
  CHECK(b.driver.counters().consecutive_failures == 0);
}

TEST_CASE("a write NACKed part-way is repaired by writing the whole group again",
          "[drivers][pca9685]") {
  Bench b;
  REQUIRE(b.run_until_ready());
  REQUIRE(b.driver.set_pulse_us(0, 1500).ok());
  b.chip.fail_transfer(1, EREMOTEIO, 3);  // ON_L, ON_H, OFF_L taken; OFF_H NACKed
  CHECK_FALSE(b.driver.set_pulse_us(0, 2000).ok());
  CHECK(b.chip.output(0).off_count == 0x19A);  // 410's low byte, 307's high nibble
  REQUIRE(b.driver.set_pulse_us(0, 2000).ok());
  CHECK(b.chip.output(0).off_count == 410);
}

TEST_CASE("EXTCLK found set: bring-up refuses with a clear reason", "[drivers][pca9685]") {
  Bench b;
  const std::uint8_t extclk = 0x50;
  REQUIRE(b.chip.write_registers(0x00, &extclk, 1).ok());
  const auto r = b.step_at(0);
  CHECK(r.error == Pca9685Error::kMismatch);
  CHECK(std::string(b.driver.last_failure()).find("EXTCLK") != std::string::npos);
  CHECK(b.driver.state() == Pca9685State::kLost);
}

TEST_CASE("all_off works in any state and never puts the chip to sleep", "[drivers][pca9685]") {
  Bench b;
  REQUIRE(b.run_until_ready());
  double pulses[2] = {1500, 1500};
  REQUIRE(b.driver.set_pulses_us(0, pulses, 2).ok());
  REQUIRE(b.driver.all_off().ok());
  CHECK(b.chip.output(0).kind == Kind::kOff);
  CHECK(b.chip.output(1).kind == Kind::kOff);
  CHECK_FALSE(b.chip.sleeping());

  Bench fresh;
  CHECK(fresh.driver.all_off().ok());  // before bring-up too
}

TEST_CASE("read_channel returns what the chip holds", "[drivers][pca9685]") {
  Bench b;
  REQUIRE(b.run_until_ready());
  REQUIRE(b.driver.set_pulse_us(3, 1000).ok());
  adpilot::drivers::Pca9685ChannelReading reading;
  REQUIRE(b.driver.read_channel(3, reading).ok());
  CHECK_FALSE(reading.full_off);
  CHECK(reading.on_count == 0);
  CHECK(reading.off_count == 205);
  CHECK(reading.pulse_us == Approx(205 * 4.88));
  REQUIRE(b.driver.read_channel(4, reading).ok());
  CHECK(reading.full_off);
  CHECK(reading.pulse_us == 0.0);
}

TEST_CASE("step and channel writes do not allocate", "[drivers][pca9685]") {
  Bench b;
  b.chip.set_logging(false);
  REQUIRE(b.run_until_ready());
  std::size_t allocations = 0;
  {
    adpilot::alloc::AllocationCounter counter;
    for (int i = 0; i < 200; ++i) {
      b.now += 10000;
      b.chip.set_time_us(b.now);
      (void)b.driver.step(b.now);  // includes health checks every 200 ms
      const double pulses[2] = {1500.0 + i, 1500.0 - i};
      (void)b.driver.set_pulses_us(0, pulses, 2);
    }
    allocations = counter.count();
  }
  CHECK(allocations == 0);
  CHECK(b.driver.counters().health_checks >= 9);
}

TEST_CASE("configuration is validated with messages that name the field", "[drivers][pca9685]") {
  auto message = [](Pca9685Config c) {
    try {
      c.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  Pca9685Config c;
  CHECK(message(c).empty());
  c.frequency_hz = 2000;
  CHECK(message(c).find("frequency_hz") != std::string::npos);
  c.frequency_hz = 10;
  CHECK(message(c).find("not reachable") != std::string::npos);
  c = {};
  c.oscillator_hz = 50e6;
  CHECK(message(c).find("oscillator_hz") != std::string::npos);
  c = {};
  c.oscillator_wait_us = 100;
  CHECK(message(c).find("oscillator_wait_us") != std::string::npos);
  MockPca9685 chip;
  c = {};
  c.frequency_hz = 0;
  CHECK_THROWS_AS(Pca9685(chip, c), std::invalid_argument);
}

TEST_CASE("bring_up_blocking for tools: ready on a good chip, a clear error on a dead bus",
          "[drivers][pca9685]") {
  MockPca9685 chip;
  Pca9685 driver(chip, Pca9685Config{});
  std::int64_t now = 0;
  auto clock = [&] { return now; };
  auto sleep = [&](std::int64_t us) {
    now += us;
    chip.set_time_us(now);
  };
  adpilot::drivers::bring_up_blocking(driver, clock, sleep);
  CHECK(driver.ready());
  CHECK(chip.violations().restart_too_early == 0);

  MockPca9685 dead;
  dead.fail_all(EREMOTEIO);
  Pca9685 lost(dead, Pca9685Config{});
  try {
    adpilot::drivers::bring_up_blocking(lost, clock, sleep);
    FAIL("must throw");
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    CHECK(what.find("probe read of MODE1") != std::string::npos);
    CHECK(what.find("NACK") != std::string::npos);
  }
}
