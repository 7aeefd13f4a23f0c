// The stop path's configuration: adpilotd's loader when the file is valid, else key by key with
// safe defaults. Nothing in here throws out of load_stop_path_config().
#include "adpilot/runtime/stop_path_config.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <sstream>

#include "adpilot/runtime/daemon_config.hpp"

namespace adpilot::runtime {
namespace {

constexpr long kMaxConfigBytes = 1L << 20;  // a configuration is a few kB

std::string hex(unsigned v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02x", v);
  return b;
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

class KeyReader {
 public:
  KeyReader(std::string path, const YAML::Node& root, std::vector<std::string>& warnings)
      : path_(std::move(path)), root_(root), warnings_(warnings) {}

  void warn(const YAML::Node& at, const std::string& key, const std::string& what,
            const std::string& fallback) {
    std::string where = path_;
    if (at.IsDefined() && at.Mark().line >= 0) {
      where += ":" + std::to_string(at.Mark().line + 1);
    }
    warnings_.push_back(where + ": " + key + ": " + what + "; using " + fallback);
  }

  // The value at section.[sub.]key; undefined when absent. A section that is not a mapping is
  // reported (once per key that needed it).
  YAML::Node find(std::initializer_list<const char*> names, const std::string& fallback) {
    YAML::Node node = root_;
    std::string key;
    for (const char* n : names) {
      if (!node.IsMap()) {
        warn(node, key, "is not a mapping", fallback + " for " + join(names));
        return YAML::Node(YAML::NodeType::Undefined);
      }
      const YAML::Node next = static_cast<const YAML::Node&>(node)[n];
      key += (key.empty() ? "" : ".") + std::string(n);
      if (!next.IsDefined()) {
        return next;
      }
      node.reset(next);  // rebind: Node::operator= would overwrite the tree's value
    }
    return node;
  }

  static std::string join(std::initializer_list<const char*> names) {
    std::string key;
    for (const char* n : names) {
      key += (key.empty() ? "" : ".") + std::string(n);
    }
    return key;
  }

  std::string text(std::initializer_list<const char*> names, const std::string& fallback,
                   bool required) {
    const YAML::Node n = find(names, fallback);
    if (!n.IsDefined() || n.IsNull()) {
      if (required) {
        warn(root_, join(names), "missing", fallback);
      }
      return fallback;
    }
    if (!n.IsScalar() || n.Scalar().empty()) {
      warn(n, join(names), "must be a non-empty path", fallback);
      return fallback;
    }
    return n.Scalar();
  }

  long integer(std::initializer_list<const char*> names, long lo, long hi, long fallback,
               bool hex_range) {
    const std::string fb =
        hex_range ? hex(static_cast<unsigned>(fallback)) : std::to_string(fallback);
    const YAML::Node n = find(names, fb);
    if (!n.IsDefined() || n.IsNull()) {
      return fallback;
    }
    long v = 0;
    bool ok = n.IsScalar();
    if (ok) {
      const std::string& t = n.Scalar();
      char* end = nullptr;
      errno = 0;
      v = std::strtol(t.c_str(), &end, 0);  // decimal or 0x.. hexadecimal
      ok = !t.empty() && *end == '\0' && errno == 0 &&
           (t.size() < 2 || t[0] != '0' || t[1] == 'x' || t[1] == 'X' || t == "0");
    }
    if (!ok || v < lo || v > hi) {
      const std::string range =
          hex_range
              ? "[" + hex(static_cast<unsigned>(lo)) + ", " + hex(static_cast<unsigned>(hi)) + "]"
              : "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
      warn(n, join(names),
           "'" + (n.IsScalar() ? n.Scalar() : std::string("?")) + "' is not an integer in " + range,
           fb);
      return fallback;
    }
    return v;
  }

  double real(std::initializer_list<const char*> names, double lo, double hi, double fallback) {
    const YAML::Node n = find(names, number(fallback));
    if (!n.IsDefined() || n.IsNull()) {
      return fallback;
    }
    double v = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v) || v < lo ||
        v > hi) {
      warn(n, join(names),
           "'" + (n.IsScalar() ? n.Scalar() : std::string("?")) + "' is not a number in [" +
               number(lo) + ", " + number(hi) + "]",
           number(fallback));
      return fallback;
    }
    return v;
  }

  YAML::Node at(std::initializer_list<const char*> names) {
    YAML::Node node = root_;
    for (const char* n : names) {
      if (!node.IsMap()) {
        return YAML::Node(YAML::NodeType::Undefined);
      }
      const YAML::Node next = static_cast<const YAML::Node&>(node)[n];
      node.reset(next);
    }
    return node;
  }

 private:
  std::string path_;
  YAML::Node root_;
  std::vector<std::string>& warnings_;
};

// Reads a regular file of bounded size without blocking (a FIFO or a device in its place must not
// hang the stop path). Empty string and `error` set on failure.
std::string read_small_file(const std::string& path, std::string& error) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    error = std::strerror(errno);
    return {};
  }
  struct stat st {};
  std::string text;
  if (::fstat(fd, &st) != 0) {
    error = std::strerror(errno);
  } else if (!S_ISREG(st.st_mode)) {
    error = "not a regular file";
  } else if (st.st_size > kMaxConfigBytes) {
    error = "larger than " + std::to_string(kMaxConfigBytes) + " bytes";
  } else {
    char buf[4096];
    ssize_t n = 0;
    while ((n = ::read(fd, buf, sizeof buf)) > 0 &&
           static_cast<long>(text.size()) <= kMaxConfigBytes) {
      text.append(buf, static_cast<std::size_t>(n));
    }
    if (n < 0) {
      error = std::strerror(errno);
    }
  }
  ::close(fd);
  return error.empty() ? text : std::string();
}

std::string all_defaults_text(const StopPathConfig& d) {
  return "the defaults (" + d.i2c_device + " address " + hex(d.pca9685_address) + ", channels " +
         std::to_string(d.steering_channel) + " and " + std::to_string(d.throttle_channel) +
         " at " + number(d.steering_neutral_us) + " us, " + number(d.chip.frequency_hz) + " Hz)";
}

}  // namespace

StopPathConfig load_stop_path_config(const std::string& path, std::vector<std::string>& warnings) {
  StopPathConfig out;
  std::string error;
  const std::string text = read_small_file(path, error);
  if (!error.empty()) {
    warnings.push_back(path + ": cannot read the configuration (" + error + "); using " +
                       all_defaults_text(out));
    return out;
  }
  // The daemon's own loader first: on a valid file the stop path uses exactly the daemon's values.
  try {
    const DaemonConfig c = load_daemon_config(path);
    out.i2c_device = c.devices.i2c_device;
    out.pca9685_address = c.devices.pca9685_address;
    out.steering_channel = c.devices.steering_channel;
    out.throttle_channel = c.devices.throttle_channel;
    out.chip = c.pwm.chip;
    out.steering_neutral_us = c.pwm.actuation.steering.centre_pulse_us;
    out.throttle_neutral_us = c.pwm.actuation.esc.neutral_pulse_us;
    return out;
  } catch (const std::exception& e) {
    warnings.push_back(std::string(e.what()) +
                       " (ignored by the stop path, which reads only the keys it needs)");
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    warnings.push_back(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML (" + e.msg +
                       "); using " + all_defaults_text(out));
    return out;
  }
  if (!root.IsMap()) {
    warnings.push_back(path + ": the top level is not a mapping; using " + all_defaults_text(out));
    return out;
  }
  KeyReader r(path, root, warnings);
  const StopPathConfig d;
  out.i2c_device = r.text({"devices", "i2c_device"}, d.i2c_device, true);
  out.pca9685_address = static_cast<std::uint8_t>(
      r.integer({"devices", "pca9685_address"}, 0x03, 0x77, d.pca9685_address, true));
  out.steering_channel = static_cast<int>(
      r.integer({"devices", "steering_channel"}, 0, 15, d.steering_channel, false));
  out.throttle_channel = static_cast<int>(
      r.integer({"devices", "throttle_channel"}, 0, 15, d.throttle_channel, false));
  if (out.steering_channel == out.throttle_channel) {
    r.warn(r.at({"devices", "throttle_channel"}), "devices.throttle_channel",
           "equals steering_channel", "channel " + std::to_string(out.steering_channel) + " only");
  }
  out.chip.oscillator_hz =
      r.real({"pwm", "chip", "oscillator_hz"}, 20e6, 30e6, d.chip.oscillator_hz);
  out.chip.frequency_hz = r.real({"pwm", "chip", "frequency_hz"}, 1e-3, 1e6, d.chip.frequency_hz);
  try {
    out.chip.validate();
  } catch (const std::exception& e) {
    r.warn(r.at({"pwm", "chip", "frequency_hz"}), "pwm.chip.frequency_hz", e.what(),
           number(d.chip.frequency_hz));
    out.chip.frequency_hz = d.chip.frequency_hz;
  }
  out.steering_neutral_us = r.real({"pwm", "steering", "centre_pulse_us"}, kStopPathMinPulseUs,
                                   kStopPathMaxPulseUs, d.steering_neutral_us);
  out.throttle_neutral_us = r.real({"pwm", "esc", "neutral_pulse_us"}, kStopPathMinPulseUs,
                                   kStopPathMaxPulseUs, d.throttle_neutral_us);
  return out;
}

}  // namespace adpilot::runtime
