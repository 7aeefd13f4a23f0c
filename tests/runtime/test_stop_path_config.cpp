// The stop path's configuration: a broken configuration must still give the
// neutral pulses. Broken copies of config/adpilot.yaml: a bad unrelated key, a bad needed key,
// unparsable YAML, a missing file, a FIFO in its place. Expected values come from the valid file
// through adpilotd's own loader, and from the documented defaults.
#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/stop_path_config.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace {

using adpilot::runtime::StopPathConfig;

const std::string kCarConfig = std::string(ADPILOT_SOURCE_DIR) + "/config/adpilot.yaml";

// The car configuration with the first line starting (after indentation) with `key:` replaced
// by `replacement`; `line` is set to that line's 1-based number.
std::string edit(const std::string& key, const std::string& replacement, int& line) {
  std::istringstream in(adpilot::test::file_text(kCarConfig));
  std::string out, l;
  int n = 0;
  line = 0;
  while (std::getline(in, l)) {
    ++n;
    const auto start = l.find_first_not_of(' ');
    if (line == 0 && start != std::string::npos &&
        l.compare(start, key.size() + 1, key + ":") == 0) {
      l = l.substr(0, start) + replacement;
      line = n;
    }
    out += l + "\n";
  }
  REQUIRE(line > 0);
  return out;
}

bool has_warning(const std::vector<std::string>& warnings, const std::string& text) {
  for (const std::string& w : warnings) {
    if (w.find(text) != std::string::npos) {
      return true;
    }
  }
  return false;
}

void require_same(const StopPathConfig& a, const StopPathConfig& b) {
  REQUIRE(a.i2c_device == b.i2c_device);
  REQUIRE(a.pca9685_address == b.pca9685_address);
  REQUIRE(a.steering_channel == b.steering_channel);
  REQUIRE(a.throttle_channel == b.throttle_channel);
  REQUIRE(a.chip.frequency_hz == b.chip.frequency_hz);
  REQUIRE(a.chip.oscillator_hz == b.chip.oscillator_hz);
  REQUIRE(a.steering_neutral_us == b.steering_neutral_us);
  REQUIRE(a.throttle_neutral_us == b.throttle_neutral_us);
}

// The documented defaults (`adpilot pwm --help`, config/adpilot.yaml).
void require_defaults(const StopPathConfig& c) {
  REQUIRE(c.i2c_device == "/dev/i2c-8");
  REQUIRE(c.pca9685_address == 0x40);
  REQUIRE(c.steering_channel == 0);
  REQUIRE(c.throttle_channel == 1);
  REQUIRE(c.chip.frequency_hz == 50.0);
  REQUIRE(c.chip.oscillator_hz == 25e6);
  REQUIRE(c.steering_neutral_us == 1500.0);
  REQUIRE(c.throttle_neutral_us == 1500.0);
}

}  // namespace

TEST_CASE("a valid configuration gives the daemon's own values and no warning", "[stop-path]") {
  std::vector<std::string> warnings;
  const StopPathConfig c = adpilot::runtime::load_stop_path_config(kCarConfig, warnings);
  REQUIRE(warnings.empty());
  const adpilot::runtime::DaemonConfig d = adpilot::runtime::load_daemon_config(kCarConfig);
  REQUIRE(c.i2c_device == d.devices.i2c_device);
  REQUIRE(c.pca9685_address == d.devices.pca9685_address);
  REQUIRE(c.steering_channel == d.devices.steering_channel);
  REQUIRE(c.throttle_channel == d.devices.throttle_channel);
  REQUIRE(c.chip.frequency_hz == d.pwm.chip.frequency_hz);
  REQUIRE(c.chip.oscillator_hz == d.pwm.chip.oscillator_hz);
  REQUIRE(c.steering_neutral_us == d.pwm.actuation.steering.centre_pulse_us);
  REQUIRE(c.throttle_neutral_us == d.pwm.actuation.esc.neutral_pulse_us);
}

TEST_CASE(
    "a bad unrelated key is a warning naming file, line and key, and the needed keys are read",
    "[stop-path]") {
  adpilot::test::TempDir dir;
  std::vector<std::string> none;
  const StopPathConfig valid = adpilot::runtime::load_stop_path_config(kCarConfig, none);
  int line = 0;
  std::string text = edit("mass_kg", "mass_kg: -3.0", line);
  const std::string path = dir.write("bad_unrelated.yaml", text);
  std::vector<std::string> warnings;
  const StopPathConfig c = adpilot::runtime::load_stop_path_config(path, warnings);
  REQUIRE(has_warning(warnings, path + ":" + std::to_string(line) + ": vehicle.mass_kg"));
  require_same(c, valid);

  int l2 = 0;
  const std::string custom = dir.write(
      "custom.yaml",
      edit("i2c_device", "i2c_device: /dev/i2c-3", l2).replace(0, 0, "bogus_section: 1\n"));
  warnings.clear();
  const StopPathConfig k = adpilot::runtime::load_stop_path_config(custom, warnings);
  REQUIRE(has_warning(warnings, custom + ":1: bogus_section"));
  REQUIRE(k.i2c_device == "/dev/i2c-3");
}

TEST_CASE("a bad needed key falls back to its default alone, with a warning", "[stop-path]") {
  adpilot::test::TempDir dir;
  int line = 0;
  std::string text = edit("pca9685_address", "pca9685_address: 0x99", line);
  int steering_line = 0;
  {
    // Also move the steering servo to channel 4: the other needed keys keep their values.
    std::istringstream in(text);
    std::string out, l;
    int n = 0;
    while (std::getline(in, l)) {
      ++n;
      if (l.find("steering_channel:") != std::string::npos && steering_line == 0) {
        l = "  steering_channel: 4";
        steering_line = n;
      }
      if (l.find("centre_pulse_us:") != std::string::npos) {
        l = "    centre_pulse_us: nonsense";
      }
      out += l + "\n";
    }
    text = out;
  }
  const std::string path = dir.write("bad_needed.yaml", text);
  std::vector<std::string> warnings;
  const StopPathConfig c = adpilot::runtime::load_stop_path_config(path, warnings);
  REQUIRE(has_warning(warnings, path + ":" + std::to_string(line) +
                                    ": devices.pca9685_address: '0x99' is not an integer in "
                                    "[0x03, 0x77]; using 0x40"));
  REQUIRE(has_warning(warnings,
                      "pwm.steering.centre_pulse_us: 'nonsense' is not a number in "
                      "[800, 2200]; using 1500"));
  REQUIRE(c.pca9685_address == 0x40);
  REQUIRE(c.steering_channel == 4);
  REQUIRE(c.throttle_channel == 1);
  REQUIRE(c.steering_neutral_us == 1500.0);
  REQUIRE(c.i2c_device == "/dev/i2c-8");  // as written in config/adpilot.yaml

  // A pulse outside the actuation range and a chip frequency no prescale reaches.
  int l3 = 0;
  const std::string p3 = dir.write("bad_freq.yaml", edit("frequency_hz", "frequency_hz: 5000", l3));
  warnings.clear();
  const StopPathConfig f = adpilot::runtime::load_stop_path_config(p3, warnings);
  REQUIRE(has_warning(warnings, p3 + ":" + std::to_string(l3) + ": pwm.chip.frequency_hz"));
  REQUIRE(f.chip.frequency_hz == 50.0);
}

TEST_CASE("unparsable YAML, a missing file or a FIFO give the documented defaults", "[stop-path]") {
  adpilot::test::TempDir dir;
  std::vector<std::string> warnings;
  const std::string broken = dir.write("broken.yaml", "devices:\n  i2c_device: [/dev/i2c-3\n");
  require_defaults(adpilot::runtime::load_stop_path_config(broken, warnings));
  REQUIRE(has_warning(warnings, broken + ":"));
  REQUIRE(has_warning(warnings, "not valid YAML"));

  warnings.clear();
  const std::string missing = dir.path() + "/missing.yaml";
  require_defaults(adpilot::runtime::load_stop_path_config(missing, warnings));
  REQUIRE(has_warning(warnings, missing + ": cannot read the configuration"));

  warnings.clear();
  const std::string fifo = dir.path() + "/fifo.yaml";
  REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
  require_defaults(adpilot::runtime::load_stop_path_config(fifo, warnings));  // does not block
  REQUIRE(has_warning(warnings, "not a regular file"));

  warnings.clear();
  const std::string list = dir.write("list.yaml", "- 1\n- 2\n");
  require_defaults(adpilot::runtime::load_stop_path_config(list, warnings));
  REQUIRE(has_warning(warnings, "top level is not a mapping"));

  warnings.clear();
  const std::string no_devices = dir.write("no_devices.yaml", "devices: 3\n");
  require_defaults(adpilot::runtime::load_stop_path_config(no_devices, warnings));
  REQUIRE(has_warning(warnings, "devices: is not a mapping"));
}
