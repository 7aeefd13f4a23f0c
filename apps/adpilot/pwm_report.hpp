// adpilot pwm's report: what one bench run did and the printers of what the chip then holds
// (read back over the bus; with --mock also the register writes and the emitted pulses).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"

namespace adpilot::cli::pwm {

struct ChannelSet {
  int channel;
  double pulse_us;
};

struct Sweep {
  int channel = -1;  // -1: no sweep
  double from = 1000, to = 2000, step = 10, dwell_ms = 40;
  int steps = 0;  // steps written
};

// What one run did, for the printers.
struct PwmRun {
  std::string device;
  std::uint8_t address = 0;
  drivers::Pca9685Config config;
  std::vector<ChannelSet> report;
  Sweep sweep;
};

// Throws std::runtime_error "<what> failed[: <errno text>]" unless r is ok.
void check(const drivers::Pca9685Result& r, const std::string& what);

// Each channel once, with the last pulse the plan set on it.
std::vector<ChannelSet> last_pulses(const std::vector<ChannelSet>& plan);

// What the chip holds, read back over the bus, as one JSON object / as text. `chip` is the
// register model under --mock (its writes and emitted pulses are printed too), else null.
void print_json(drivers::Pca9685& driver, const hal::mock::MockPca9685* chip, const PwmRun& run);
void print_text(drivers::Pca9685& driver, const hal::mock::MockPca9685* chip, const PwmRun& run);

}  // namespace adpilot::cli::pwm
