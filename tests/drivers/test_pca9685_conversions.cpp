// PCA9685 datasheet conversions: prescale (Eq. 1, §7.3.5), achieved frame rate, pulse ↔ counts,
// oscillator calibration. Truths: the worked table of pca9685.md §1.12 (computed from the
// datasheet formula), the formula itself re-evaluated here with std::lround over a grid, and
// round trips.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <limits>

#include "adpilot/drivers/pca9685.hpp"

namespace p = adpilot::drivers::pca9685;

// The conversions are usable at compile time (and so free of hidden state).
static_assert(p::prescale_for(50.0, 25e6) == 121, "datasheet Eq. 1 at 50 Hz");
static_assert(p::pulse_us_to_counts(1500.0, 121, 25e6) == 307, "1500 µs at prescale 121");
static_assert(p::encode_pulse(307)[2] == 0x33 && p::encode_pulse(307)[3] == 0x01, "OFF = 0x133");

TEST_CASE("prescale and achieved frequency match the datasheet worked table",
          "[drivers][pca9685]") {
  struct Row {
    double frequency_hz, oscillator_hz;
    int prescale;
    double achieved_hz;
  };
  // pca9685.md §1.12, round(x) − 1 column.
  const Row rows[] = {
      {50, 25.0e6, 121, 50.03},  {50, 26.0e6, 126, 49.98},  {50, 26.075e6, 126, 50.13},
      {50, 27.0e6, 131, 49.94},  {60, 25.0e6, 101, 59.84},  {100, 25.0e6, 60, 100.06},
      {200, 25.0e6, 30, 196.89}, {333, 25.0e6, 17, 339.08}, {400, 25.0e6, 14, 406.90},
  };
  for (const Row& r : rows) {
    INFO(r.frequency_hz << " Hz at " << r.oscillator_hz << " Hz");
    CHECK(p::ideal_prescale(r.frequency_hz, r.oscillator_hz) == r.prescale);
    CHECK(p::prescale_for(r.frequency_hz, r.oscillator_hz) == r.prescale);
    const double achieved =
        p::frequency_from_prescale(static_cast<std::uint8_t>(r.prescale), r.oscillator_hz);
    CHECK(achieved == Approx(r.achieved_hz).margin(0.005));
  }
  // UM10574 examples: the power-on prescale 0x1E gives ~197 Hz, 3 gives 1526 Hz, 255 gives 24 Hz.
  CHECK(p::frequency_from_prescale(0x1E, 25e6) == Approx(196.9).margin(0.1));
  CHECK(p::frequency_from_prescale(3, 25e6) == Approx(1525.9).margin(0.1));
  CHECK(p::frequency_from_prescale(255, 25e6) == Approx(23.84).margin(0.01));
}

TEST_CASE("prescale equals round(osc / (4096 f)) − 1 over a grid, clamped to 3..255",
          "[drivers][pca9685]") {
  for (double osc = 23e6; osc <= 27e6; osc += 0.25e6) {
    for (double f = 20.0; f <= 2000.0; f *= 1.037) {
      const long truth = std::lround(osc / (4096.0 * f)) - 1;
      INFO("f = " << f << " osc = " << osc);
      CHECK(p::ideal_prescale(f, osc) == truth);
      CHECK(p::prescale_in_range(f, osc) == (truth >= 3 && truth <= 255));
      const long clamped = truth < 3 ? 3 : (truth > 255 ? 255 : truth);
      CHECK(p::prescale_for(f, osc) == clamped);
    }
  }
  CHECK(p::ideal_prescale(0.0, 25e6) == -1);
  CHECK(p::ideal_prescale(-50.0, 25e6) == -1);
  CHECK(p::ideal_prescale(std::numeric_limits<double>::quiet_NaN(), 25e6) == -1);
  CHECK_FALSE(p::prescale_in_range(2000.0, 25e6));  // above 1526 Hz
  CHECK_FALSE(p::prescale_in_range(23.0, 25e6));    // below 24 Hz
}

TEST_CASE("pulse to counts: the known values at 50 Hz and 25 MHz", "[drivers][pca9685]") {
  // tick = (121 + 1) / 25 MHz = 4.88 µs (pca9685.md §1.12 resolution note)
  CHECK(p::count_duration_us(121, 25e6) == Approx(4.88));
  CHECK(p::pulse_us_to_counts(1000.0, 121, 25e6) == 205);  // 204.92
  CHECK(p::pulse_us_to_counts(1500.0, 121, 25e6) == 307);  // 307.38
  CHECK(p::pulse_us_to_counts(2000.0, 121, 25e6) == 410);  // 409.84
  // pca9685.md §2.11: code assuming 25 MHz programs 307 for 1500 µs; a 26 MHz chip then emits
  // ~1441 µs and a 24 MHz chip ~1561 µs.
  CHECK(p::counts_to_pulse_us(307, 121, 26e6) == Approx(1440.6).margin(0.1));
  CHECK(p::counts_to_pulse_us(307, 121, 24e6) == Approx(1560.6).margin(0.1));
}

TEST_CASE("pulse to counts clamps to 1..4095 and survives bad input", "[drivers][pca9685]") {
  CHECK(p::pulse_us_to_counts(0.0, 121, 25e6) == 1);
  CHECK(p::pulse_us_to_counts(-5.0, 121, 25e6) == 1);
  CHECK(p::pulse_us_to_counts(std::numeric_limits<double>::quiet_NaN(), 121, 25e6) == 1);
  CHECK(p::pulse_us_to_counts(1e12, 121, 25e6) == 4095);
  CHECK(p::pulse_us_to_counts(std::numeric_limits<double>::infinity(), 121, 25e6) == 4095);
  CHECK(p::pulse_us_to_counts(20000.0, 121, 25e6) == 4095);  // a whole 20 ms frame
}

TEST_CASE("counts round-trip exactly, pulses round-trip within half a count",
          "[drivers][pca9685]") {
  for (const double osc : {23e6, 25e6, 25.63071e6, 27e6}) {
    for (const std::uint8_t prescale : {std::uint8_t{3}, std::uint8_t{60}, std::uint8_t{121},
                                        std::uint8_t{126}, std::uint8_t{255}}) {
      const double tick = p::count_duration_us(prescale, osc);
      for (std::uint16_t c = 1; c <= 4095; ++c) {
        const double us = p::counts_to_pulse_us(c, prescale, osc);
        REQUIRE(p::pulse_us_to_counts(us, prescale, osc) == c);
      }
      for (double us = tick; us <= 4095 * tick; us += tick * 0.37) {
        const double back =
            p::counts_to_pulse_us(p::pulse_us_to_counts(us, prescale, osc), prescale, osc);
        REQUIRE(std::abs(back - us) <= tick / 2 + 1e-9);
      }
    }
  }
}

TEST_CASE("oscillator calibration from a measured frame rate or pulse", "[drivers][pca9685]") {
  // Frame rate: the inverse of frequency_from_prescale.
  for (const double osc : {24.06e6, 25e6, 26.075e6}) {
    const double measured = p::frequency_from_prescale(121, osc);
    CHECK(p::oscillator_from_frequency(measured, 121) == Approx(osc));
  }
  // PX4 PR #27425: with 26.075 MHz assumed, 1500 µs was commanded (prescale 126, 308 counts) and
  // 1570 µs measured; the chip therefore runs at 308 × 127 / 1570 µs = 24.915 MHz, close to the
  // 25 MHz the PR went back to.
  const std::uint8_t prescale = p::prescale_for(50.0, 26.075e6);
  const std::uint16_t counts = p::pulse_us_to_counts(1500.0, prescale, 26.075e6);
  CHECK(prescale == 126);
  CHECK(counts == 308);
  CHECK(p::oscillator_from_pulse(counts, prescale, 1570.0) == Approx(24.915e6).margin(1e3));
}

TEST_CASE("channel register encodings", "[drivers][pca9685]") {
  CHECK(p::encode_pulse(307) == p::ChannelRegisters{0x00, 0x00, 0x33, 0x01});
  CHECK(p::encode_pulse(4095) == p::ChannelRegisters{0x00, 0x00, 0xFF, 0x0F});
  CHECK(p::kFullOffRegisters == p::ChannelRegisters{0x00, 0x00, 0x00, 0x10});
  CHECK(p::led_on_l(0) == 0x06);
  CHECK(p::led_on_l(15) == 0x42);
  CHECK(p::address_of(p::Register::kPreScale) == 0xFE);
  CHECK(p::kMode1Sleep == 0x30);
  CHECK(p::kMode1Restart == 0xA0);
}
