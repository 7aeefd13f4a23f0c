// adpilot pwm's report: register names, the register-write log of the model, the read-back of
// every channel the run set (PCA9685 datasheet Table 3 for the names, §7.3.3 for the LEDn_ON/OFF
// 12-bit counts).
#include "pwm_report.hpp"

#include <cstdio>
#include <iostream>
#include <stdexcept>

#include "adpilot/hal/i2c_bus.hpp"
#include "adpilot/json.hpp"

namespace adpilot::cli::pwm {
namespace {

std::string hex(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02x", v);
  return b;
}

std::string register_name(std::uint8_t reg) {
  static const char* const kFixed[] = {"MODE1",   "MODE2",   "SUBADR1",
                                       "SUBADR2", "SUBADR3", "ALLCALLADR"};
  static const char* const kLed[] = {"ON_L", "ON_H", "OFF_L", "OFF_H"};
  static const char* const kAll[] = {"ALL_LED_ON_L",  "ALL_LED_ON_H", "ALL_LED_OFF_L",
                                     "ALL_LED_OFF_H", "PRE_SCALE",    "TESTMODE"};
  if (reg < 0x06) {
    return kFixed[reg];
  }
  if (reg <= 0x45) {
    return "LED" + std::to_string((reg - 6) / 4) + "_" + kLed[(reg - 6) % 4];
  }
  if (reg >= 0xFA) {
    return kAll[reg - 0xFA];
  }
  return "reserved";
}

std::string register_writes_json(const hal::mock::MockPca9685& chip) {
  std::string writes = "[";
  for (const auto& t : chip.log()) {
    if (t.read) {
      continue;
    }
    std::string data = "[";
    for (std::size_t i = 0; i < t.size; ++i) {
      data += (i ? "," : "") + std::to_string(t.data[i]);
    }
    writes += (writes.size() > 1 ? "," : "") + json::Object()
                                                   .num("register", t.start_register)
                                                   .str("name", register_name(t.start_register))
                                                   .raw("data", data + "]")
                                                   .num("errno", t.error_number)
                                                   .done();
  }
  return writes + "]";
}

}  // namespace

void check(const drivers::Pca9685Result& r, const std::string& what) {
  if (!r.ok()) {
    throw std::runtime_error(what + " failed" +
                             (r.error == drivers::Pca9685Error::kBus
                                  ? ": " + hal::describe_i2c_error(r.error_number)
                                  : std::string()));
  }
}

std::vector<ChannelSet> last_pulses(const std::vector<ChannelSet>& plan) {
  std::vector<ChannelSet> report;
  for (const ChannelSet& s : plan) {
    bool seen = false;
    for (auto& r : report) {
      if (r.channel == s.channel) {
        r.pulse_us = s.pulse_us;
        seen = true;
      }
    }
    if (!seen) {
      report.push_back(s);
    }
  }
  return report;
}

// What the chip holds, read back over the bus, as one JSON object.
void print_json(drivers::Pca9685& driver, const hal::mock::MockPca9685* chip, const PwmRun& run) {
  std::string channels = "[";
  for (const ChannelSet& s : run.report) {
    drivers::Pca9685ChannelReading rb;
    check(driver.read_channel(s.channel, rb), "read-back of channel " + std::to_string(s.channel));
    json::Object o;
    o.num("channel", s.channel)
        .num("pulse_us", rb.pulse_us)
        .num("requested_pulse_us", s.pulse_us)
        .num("on", rb.on_count)
        .num("off", rb.off_count);
    if (chip != nullptr) {
      o.num("emitted_pulse_us", chip->pulse_us(s.channel));
    }
    channels += (channels.size() > 1 ? "," : "") + o.done();
  }
  channels += "]";
  json::Object out;
  out.boolean("mock", chip != nullptr)
      .str("device", run.device)
      .num("address", run.address)
      .num("requested_frequency_hz", run.config.frequency_hz)
      .num("oscillator_hz", run.config.oscillator_hz)
      .num("prescale", driver.prescale())
      .num("frequency_hz", driver.achieved_frequency_hz())
      .num("count_us",
           drivers::pca9685::count_duration_us(driver.prescale(), run.config.oscillator_hz))
      .raw("channels", channels);
  if (run.sweep.channel >= 0) {
    out.raw("sweep",
            json::Object().num("channel", run.sweep.channel).num("steps", run.sweep.steps).done());
  }
  if (chip != nullptr) {
    out.raw("writes", register_writes_json(*chip));
  }
  std::cout << out.done() << "\n";
}

// What the chip holds, read back over the bus, as text (with the register writes for --mock).
void print_text(drivers::Pca9685& driver, const hal::mock::MockPca9685* chip, const PwmRun& run) {
  const double tick_us =
      drivers::pca9685::count_duration_us(driver.prescale(), run.config.oscillator_hz);
  char line[256];
  std::snprintf(
      line, sizeof line,
      "PCA9685%s on %s at %s: prescale %u, %.3f Hz (requested %.3f Hz), oscillator "
      "%.6f MHz, %.3f us per count\n",
      chip != nullptr ? " (mock)" : "",
      chip != nullptr ? ("the register model of " + run.device).c_str() : run.device.c_str(),
      hex(run.address).c_str(), static_cast<unsigned>(driver.prescale()),
      driver.achieved_frequency_hz(), run.config.frequency_hz, run.config.oscillator_hz / 1e6,
      tick_us);
  std::cout << line;
  if (chip != nullptr) {
    std::cout << "register writes:\n";
    for (const auto& t : chip->log()) {
      if (t.read) {
        continue;
      }
      std::string bytes;
      for (std::size_t i = 0; i < t.size; ++i) {
        bytes += " " + hex(t.data[i]);
      }
      std::snprintf(line, sizeof line, "  #%-3llu t=%7lld us  %s %-14s%s\n",
                    static_cast<unsigned long long>(t.index), static_cast<long long>(t.time_us),
                    hex(t.start_register).c_str(), register_name(t.start_register).c_str(),
                    bytes.c_str());
      std::cout << line;
    }
  }
  for (const ChannelSet& s : run.report) {
    drivers::Pca9685ChannelReading rb;
    check(driver.read_channel(s.channel, rb), "read-back of channel " + std::to_string(s.channel));
    std::snprintf(line, sizeof line, "channel %2d: requested %.1f us -> ON %u OFF %u -> %.2f us",
                  s.channel, s.pulse_us, static_cast<unsigned>(rb.on_count),
                  static_cast<unsigned>(rb.off_count), rb.pulse_us);
    std::cout << line;
    if (chip != nullptr) {
      std::snprintf(line, sizeof line, " (model emits %.2f us)", chip->pulse_us(s.channel));
      std::cout << line;
    }
    std::cout << "\n";
  }
  if (run.report.empty()) {
    std::cout << "all channels off (no --set, --sweep or --neutral given)\n";
  }
}

}  // namespace adpilot::cli::pwm
