// config/adpilot.yaml (car) and config/sim.yaml (simulator) → DaemonConfig, plus the optional
// scenario file, and describe() for --check-config.
//
// Limits live in the core structs' validate() functions where they exist: keys are read with
// their type checked, the section is validated by its owner, and the owner's message (which names
// the field and its range) is re-thrown as a ConfigError at the offending key's line. Keys that
// no core struct validates (devices, lane, control, runtime, storage, sim, the scenario) are
// range-checked here while they are read.
#include "adpilot/runtime/daemon_config.hpp"

#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/state_reconstruction.hpp"
#include "adpilot/runtime/yaml_reader.hpp"
#include "adpilot/safety/gap_checker.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "config_keys.hpp"

namespace adpilot::runtime {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxSpeedBins = 16;  // the controller's per-bin arrays (runtime::Controller)
constexpr double kStepRatioTolerance = 1e-9;

std::string range_text(double lo, double hi) {
  std::ostringstream s;
  s << "[" << lo << ", " << hi << "]";
  return s.str();
}

// A key name → the YAML node where it is written (the key itself, so that the line is the
// key's even for block sequences), or the map when the key is absent.
YAML::Node key_node(const YAML::Node& map, const std::string& key) {
  if (map.IsDefined() && map.IsMap()) {
    for (const auto& item : map) {
      if (item.first.as<std::string>() == key) {
        return item.first;
      }
    }
  }
  return map;
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

// An integer scalar; 0x-prefixed hexadecimal is parsed here rather than relying on the yaml-cpp
// version's stream conversion (I2C addresses are written in hex).
bool parse_long(const YAML::Node& node, long& v) {
  if (!node.IsScalar()) {
    return false;
  }
  const std::string& t = node.Scalar();
  if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
    char* end = nullptr;
    v = std::strtol(t.c_str() + 2, &end, 16);
    return end != t.c_str() + 2 && *end == '\0';
  }
  return YAML::convert<long>::decode(node, v);
}

bool has(const YAML::Node& map, const std::string& key) {
  return map.IsDefined() && map.IsMap() && map[key].IsDefined();
}

// Where a validator's field name points: the key `key` of `map`, reported as `path.key`.
struct Field {
  std::string needle;  // the field name as the validator writes it
  YAML::Node map;
  std::string path;
  std::string key;
};

// Typed access on top of YamlReader (which has the file name and the error format). Every getter
// with a fallback treats an absent key as "use the struct default".
class Reader {
 public:
  explicit Reader(const YamlReader& y) : y_(y) {}
  const YamlReader& yaml() const { return y_; }

  [[noreturn]] void fail_key(const YAML::Node& map, const std::string& path, const std::string& key,
                             const std::string& message) const {
    y_.fail(key_node(map, key), join(path, key), message);
  }

  // The mapping `key` under `parent`; undefined when absent and not required.
  YAML::Node map(const YAML::Node& parent, const std::string& parent_path, const std::string& key,
                 std::initializer_list<const char*> allowed, bool required) const {
    const std::string path = join(parent_path, key);
    if (!has(parent, key)) {
      if (required) {
        if (parent_path.empty()) {
          throw ConfigError(y_.path() + ": " + key + ": missing section");
        }
        y_.fail(parent, path, "missing key");
      }
      return YAML::Node(YAML::NodeType::Undefined);
    }
    const YAML::Node node = parent[key];
    if (!node.IsMap()) {
      y_.fail(key_node(parent, key), path, "must be a mapping of keys");
    }
    check_keys(node, path, allowed);
    return node;
  }

  void check_keys(const YAML::Node& node, const std::string& path,
                  std::initializer_list<const char*> allowed) const {
    for (const auto& item : node) {
      const std::string key = item.first.as<std::string>();
      bool known = false;
      std::string list;
      for (const char* a : allowed) {
        known = known || key == a;
        list += (list.empty() ? "" : ", ") + std::string(a);
      }
      if (!known) {
        y_.fail(item.first, join(path, key), "unknown key (known: " + list + ")");
      }
    }
  }

  YAML::Node value(const YAML::Node& map, const std::string& path, const std::string& key) const {
    const YAML::Node node = map[key];
    if (!node.IsDefined() || node.IsNull()) {
      y_.fail(map, join(path, key), "missing key");
    }
    return node;
  }

  double real(const YAML::Node& map, const std::string& path, const std::string& key, double lo,
              double hi) const {
    const YAML::Node node = value(map, path, key);
    double v = 0.0;
    if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v)) {
      y_.fail(node, join(path, key),
              "'" + (node.IsScalar() ? node.Scalar() : std::string("?")) +
                  "' is not a finite number; allowed " + range_text(lo, hi));
    }
    if (v < lo || v > hi) {
      std::ostringstream s;
      s << v << " is outside the allowed range " << range_text(lo, hi);
      y_.fail(node, join(path, key), s.str());
    }
    return v;
  }
  double real_or(const YAML::Node& map, const std::string& path, const std::string& key, double lo,
                 double hi, double fallback) const {
    return has(map, key) ? real(map, path, key, lo, hi) : fallback;
  }
  // A number whose range the owning struct's validate() checks. Not a number: NaN goes to the
  // validator, so that the error it raises at this key states the allowed range.
  double any_real_or(const YAML::Node& map, const std::string& path, const std::string& key,
                     double fallback) const {
    if (!has(map, key)) {
      return fallback;
    }
    const YAML::Node node = value(map, path, key);
    double v = 0.0;
    if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v)) {
      note_bad(map, path, key, node, "a finite number");
      return std::numeric_limits<double>::quiet_NaN();
    }
    return v;
  }

  long integer(const YAML::Node& map, const std::string& path, const std::string& key, long lo,
               long hi) const {
    const YAML::Node node = value(map, path, key);
    long v = 0;
    if (!parse_long(node, v)) {
      y_.fail(node, join(path, key),
              "'" + (node.IsScalar() ? node.Scalar() : std::string("?")) +
                  "' is not an integer; allowed [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
    }
    if (v < lo || v > hi) {
      y_.fail(node, join(path, key),
              std::to_string(v) + " is outside the allowed range [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
    }
    return v;
  }
  long integer_or(const YAML::Node& map, const std::string& path, const std::string& key, long lo,
                  long hi, long fallback) const {
    return has(map, key) ? integer(map, path, key, lo, hi) : fallback;
  }
  // An integer whose range the owning struct's validate() checks; not an integer: the lowest
  // long goes to the validator (every such field has a lower bound), as any_real_or().
  long any_integer_or(const YAML::Node& map, const std::string& path, const std::string& key,
                      long fallback) const {
    if (!has(map, key)) {
      return fallback;
    }
    const YAML::Node node = value(map, path, key);
    long v = 0;
    if (!parse_long(node, v)) {
      note_bad(map, path, key, node, "an integer");
      return std::numeric_limits<long>::min();
    }
    return v;
  }

  // After every validator ran: a value that was not even a number and slipped through (e.g. a
  // field the validator ignores in this mode) is still an error.
  void check_no_bad_values() const {
    if (!bad_.empty()) {
      const Bad& b = bad_.front();
      fail_key(b.map, b.path, b.key, b.what + "; see config/adpilot.yaml for the allowed range");
    }
  }

  std::uint64_t seed_or(const YAML::Node& map, const std::string& path, const std::string& key,
                        std::uint64_t fallback) const {
    return has(map, key) ? y_.unsigned_integer(map, path, key) : fallback;
  }

  bool flag_or(const YAML::Node& map, const std::string& path, const std::string& key,
               bool fallback) const {
    if (!has(map, key)) {
      return fallback;
    }
    const YAML::Node node = value(map, path, key);
    bool v = false;
    if (!node.IsScalar() || !YAML::convert<bool>::decode(node, v)) {
      y_.fail(node, join(path, key),
              "'" + (node.IsScalar() ? node.Scalar() : std::string("?")) +
                  "' is not a boolean; allowed true, false");
    }
    return v;
  }

  std::string string(const YAML::Node& map, const std::string& path, const std::string& key,
                     bool allow_empty) const {
    const YAML::Node node = value(map, path, key);
    if (!node.IsScalar()) {
      y_.fail(node, join(path, key), "must be a string");
    }
    if (!allow_empty && node.Scalar().empty()) {
      y_.fail(node, join(path, key), "must not be empty");
    }
    return node.Scalar();
  }
  std::string string_or(const YAML::Node& map, const std::string& path, const std::string& key,
                        bool allow_empty, const std::string& fallback) const {
    return has(map, key) ? string(map, path, key, allow_empty) : fallback;
  }

  std::string choice_or(const YAML::Node& map, const std::string& path, const std::string& key,
                        std::initializer_list<const char*> choices,
                        const std::string& fallback) const {
    return has(map, key) ? y_.text(map, path, key, choices) : fallback;
  }

  std::vector<double> reals(const YAML::Node& map, const std::string& path, const std::string& key,
                            int size, double lo, double hi) const {
    return y_.numbers(map, path, key, size, lo, hi);
  }

  // A list of integers in [lo, hi]; may be empty (`[]`).
  std::vector<int> integers_or(const YAML::Node& map, const std::string& path,
                               const std::string& key, long lo, long hi,
                               const std::vector<int>& fallback) const {
    if (!has(map, key)) {
      return fallback;
    }
    const YAML::Node node = map[key];
    if (!node.IsSequence()) {
      y_.fail(key_node(map, key), join(path, key), "must be a list of integers (may be [])");
    }
    std::vector<int> out;
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node item = node[i];
      long v = 0;
      if (!parse_long(item, v) || v < lo || v > hi) {
        y_.fail(item, join(path, key) + "[" + std::to_string(i) + "]",
                "'" + (item.IsScalar() ? item.Scalar() : std::string("?")) +
                    "' is not an integer in the allowed range [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
      }
      out.push_back(static_cast<int>(v));
    }
    return out;
  }

  // Re-throws a validator's message at the key it names: the field whose needle appears first
  // in the message (the longest on a tie); `fallback` (a map) when none does.
  [[noreturn]] void raise(const std::string& message, const std::vector<Field>& fields,
                          const YAML::Node& fallback, const std::string& fallback_path) const {
    const Field* best = nullptr;
    std::size_t best_at = std::string::npos;
    for (const Field& f : fields) {
      const std::size_t at = message.find(f.needle);
      if (at == std::string::npos) {
        continue;
      }
      if (best == nullptr || at < best_at ||
          (at == best_at && f.needle.size() > best->needle.size())) {
        best = &f;
        best_at = at;
      }
    }
    if (best != nullptr) {
      if (has(best->map, best->key)) {
        std::string prefix;
        for (const Bad& b : bad_) {
          if (b.path == best->path && b.key == best->key) {
            prefix = b.what + "; ";
          }
        }
        fail_key(best->map, best->path, best->key, prefix + message);
      }
      // Not written in the file (a default that conflicts with another key): the section.
      y_.fail(best->map.IsDefined() ? best->map : fallback, best->path + "." + best->key,
              message + " (default value; set it explicitly)");
    }
    y_.fail(fallback.IsDefined() ? fallback : y_.root(), fallback_path, message);
  }

 private:
  struct Bad {
    YAML::Node map;
    std::string path, key, what;
  };
  void note_bad(const YAML::Node& map, const std::string& path, const std::string& key,
                const YAML::Node& node, const char* expected) const {
    const std::string text = node.IsScalar() ? "'" + node.Scalar() + "'" : "a list or mapping";
    bad_.push_back({map, path, key, text + " is not " + expected});
  }

  const YamlReader& y_;
  mutable std::vector<Bad> bad_;  // values that were not numbers, for the validators' errors
};

std::vector<Field> fields_of(const YAML::Node& map, const std::string& path,
                             std::initializer_list<const char*> keys) {
  std::vector<Field> out;
  for (const char* k : keys) {
    out.push_back({k, map, path, k});
  }
  return out;
}

// Runs a validator that throws std::invalid_argument and maps its message.
template <typename F>
void check_throwing(const Reader& r, F&& validate, const std::vector<Field>& fields,
                    const YAML::Node& fallback, const std::string& fallback_path) {
  try {
    validate();
  } catch (const std::invalid_argument& e) {
    r.raise(e.what(), fields, fallback, fallback_path);
  }
}

void check_message(const Reader& r, const std::string& message, const std::vector<Field>& fields,
                   const YAML::Node& fallback, const std::string& fallback_path) {
  if (!message.empty()) {
    r.raise(message, fields, fallback, fallback_path);
  }
}

safety::Request parse_request(const Reader& r, const YAML::Node& map, const std::string& path) {
  const std::string word = r.yaml().text(map, path, "request", {"left", "right", "cancel"});
  if (word == "left") {
    return safety::Request::kChangeLeft;
  }
  if (word == "right") {
    return safety::Request::kChangeRight;
  }
  return safety::Request::kCancel;
}

// A list of {time_s, request, after_learning} (config `schedule:` or scenario `requests:`).
std::vector<ScheduledRequest> read_requests(const Reader& r, const YAML::Node& parent,
                                            const std::string& key) {
  std::vector<ScheduledRequest> out;
  if (!has(parent, key)) {
    return out;
  }
  const YAML::Node list = parent[key];
  if (list.IsNull()) {
    return out;
  }
  if (!list.IsSequence()) {
    r.yaml().fail(key_node(parent, key), key,
                  "must be a list of {time_s, request: left|right|cancel, after_learning}");
  }
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node item = list[i];
    const std::string path = key + "[" + std::to_string(i) + "]";
    if (!item.IsMap()) {
      r.yaml().fail(item, path, "must be a mapping {time_s, request, after_learning}");
    }
    r.check_keys(item, path, {"time_s", "request", "after_learning"});
    ScheduledRequest s;
    s.time_s = r.real(item, path, "time_s", 0.0, 86400.0);
    s.request = parse_request(r, item, path);
    s.after_learning = r.flag_or(item, path, "after_learning", false);
    out.push_back(s);
  }
  return out;
}

std::string directory_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) {
    return ".";
  }
  return slash == 0 ? "/" : path.substr(0, slash);
}

void read_devices(const Reader& r, DaemonConfig& c) {
  const YAML::Node& root = r.yaml().root();
  const std::string p = "devices";
  const YAML::Node d =
      r.map(root, "", p,
            {"serial_device", "serial_baud", "hedgehog_address", "i2c_device", "pca9685_address",
             "steering_channel", "throttle_channel", "joystick_device", "joystick"},
            true);
  DevicesConfig& v = c.devices;
  v.serial_device = r.string(d, p, "serial_device", false);
  v.serial_baud =
      static_cast<std::uint32_t>(r.integer_or(d, p, "serial_baud", 1200, 4000000, v.serial_baud));
  v.hedgehog_address = static_cast<std::uint8_t>(r.integer_or(d, p, "hedgehog_address", 0, 255, 0));
  v.i2c_device = r.string(d, p, "i2c_device", false);
  // 7-bit I2C addresses 0x00-0x02 and 0x78-0x7F are reserved (I2C-bus specification §3.1.12).
  v.pca9685_address =
      static_cast<std::uint8_t>(r.integer_or(d, p, "pca9685_address", 0x03, 0x77, 0x40));
  v.steering_channel =
      static_cast<int>(r.integer_or(d, p, "steering_channel", 0, 15, v.steering_channel));
  v.throttle_channel =
      static_cast<int>(r.integer_or(d, p, "throttle_channel", 0, 15, v.throttle_channel));
  if (v.steering_channel == v.throttle_channel) {
    r.fail_key(d, p, "throttle_channel",
               "must differ from steering_channel (" + std::to_string(v.steering_channel) +
                   "); allowed [0, 15] without the steering channel");
  }
  v.joystick_device = r.string_or(d, p, "joystick_device", true, "");

  const std::string jp = "devices.joystick";
  const YAML::Node j =
      r.map(d, p, "joystick",
            {"steering_axis", "invert_steering", "throttle_axis", "invert_throttle", "deadzone",
             "engage_max_throttle", "manual_button", "engage_autonomous_button", "reverse_button",
             "estop_button", "change_left_button", "change_right_button"},
            false);
  hal::JoystickMapping& m = v.joystick;
  const long max_axis = hal::JoystickMapping::kMaxAxes - 1;
  const long max_button = hal::JoystickMapping::kMaxButtons - 1;
  m.steering_axis =
      static_cast<int>(r.integer_or(j, jp, "steering_axis", 0, max_axis, m.steering_axis));
  m.invert_steering = r.flag_or(j, jp, "invert_steering", m.invert_steering);
  m.throttle_axis =
      static_cast<int>(r.integer_or(j, jp, "throttle_axis", 0, max_axis, m.throttle_axis));
  m.invert_throttle = r.flag_or(j, jp, "invert_throttle", m.invert_throttle);
  m.deadzone = r.real_or(j, jp, "deadzone", 0.0, 0.499, m.deadzone);
  m.engage_max_throttle = r.real_or(j, jp, "engage_max_throttle", 0.0, 1.0, m.engage_max_throttle);
  m.manual_button =
      static_cast<int>(r.integer_or(j, jp, "manual_button", 0, max_button, m.manual_button));
  m.engage_autonomous_button = static_cast<int>(
      r.integer_or(j, jp, "engage_autonomous_button", 0, max_button, m.engage_autonomous_button));
  m.reverse_button =
      static_cast<int>(r.integer_or(j, jp, "reverse_button", 0, max_button, m.reverse_button));
  m.estop_button =
      static_cast<int>(r.integer_or(j, jp, "estop_button", 0, max_button, m.estop_button));
  m.change_left_button = static_cast<int>(
      r.integer_or(j, jp, "change_left_button", 0, max_button, m.change_left_button));
  m.change_right_button = static_cast<int>(
      r.integer_or(j, jp, "change_right_button", 0, max_button, m.change_right_button));
  // The remaining rules (axes differ, buttons all differ) are the mapping's own.
  const std::string e = m.validate();
  if (!e.empty()) {
    std::vector<Field> f;
    if (e.find("axes") != std::string::npos) {
      f.push_back({"axes", j, jp, "throttle_axis"});
    } else if (e.find("buttons") != std::string::npos) {
      f.push_back({"buttons", j, jp, "estop_button"});
    }
    r.raise(e + " (allowed: distinct axes 0.." + std::to_string(max_axis) +
                ", distinct buttons 0.." + std::to_string(max_button) + ")",
            f, j.IsDefined() ? j : d, jp);
  }
}

void read_pwm(const Reader& r, DaemonConfig& c) {
  const std::string p = "pwm";
  const YAML::Node pwm = r.map(r.yaml().root(), "", p, {"chip", "steering", "esc"}, false);
  drivers::Pca9685Config& chip = c.pwm.chip;
  const std::string cp = "pwm.chip";
  const YAML::Node ch =
      r.map(pwm, p, "chip",
            {"frequency_hz", "oscillator_hz", "oscillator_wait_us", "health_check_period_us",
             "retry_period_us", "max_consecutive_failures"},
            false);
  chip.frequency_hz = r.any_real_or(ch, cp, "frequency_hz", chip.frequency_hz);
  chip.oscillator_hz = r.any_real_or(ch, cp, "oscillator_hz", chip.oscillator_hz);
  chip.oscillator_wait_us = r.any_integer_or(ch, cp, "oscillator_wait_us", chip.oscillator_wait_us);
  chip.health_check_period_us =
      r.any_integer_or(ch, cp, "health_check_period_us", chip.health_check_period_us);
  chip.retry_period_us = r.any_integer_or(ch, cp, "retry_period_us", chip.retry_period_us);
  chip.max_consecutive_failures = static_cast<int>(
      r.integer_or(ch, cp, "max_consecutive_failures", 1, 1000, chip.max_consecutive_failures));
  check_throwing(
      r, [&] { chip.validate(); },
      fields_of(ch, cp,
                {"frequency_hz", "oscillator_hz", "oscillator_wait_us", "health_check_period_us",
                 "retry_period_us", "max_consecutive_failures"}),
      ch.IsDefined() ? ch : pwm, cp);

  actuation::SteeringConfig& s = c.pwm.actuation.steering;
  const std::string sp = "pwm.steering";
  const YAML::Node st = r.map(pwm, p, "steering",
                              {"centre_pulse_us", "pulse_at_60_deg_us", "pulse_at_120_deg_us",
                               "limit_deg", "max_rate_deg_per_s"},
                              false);
  s.centre_pulse_us = r.any_real_or(st, sp, "centre_pulse_us", s.centre_pulse_us);
  s.pulse_at_60_deg_us = r.any_real_or(st, sp, "pulse_at_60_deg_us", s.pulse_at_60_deg_us);
  s.pulse_at_120_deg_us = r.any_real_or(st, sp, "pulse_at_120_deg_us", s.pulse_at_120_deg_us);
  s.limit_deg = r.any_real_or(st, sp, "limit_deg", s.limit_deg);
  s.max_rate_deg_per_s = r.any_real_or(st, sp, "max_rate_deg_per_s", s.max_rate_deg_per_s);

  actuation::EscConfig& e = c.pwm.actuation.esc;
  const std::string ep = "pwm.esc";
  const YAML::Node es = r.map(
      pwm, p, "esc",
      {"neutral_pulse_us", "forward_start_pulse_us", "forward_max_pulse_us",
       "forward_max_speed_mps", "reverse_start_pulse_us", "reverse_max_pulse_us",
       "reverse_max_speed_mps", "speed_deadband_mps", "brake_before_reverse", "brake_pulse_us",
       "brake_s", "neutral_dwell_s", "max_accel_mps2", "max_decel_mps2", "arming_s"},
      false);
  e.neutral_pulse_us = r.any_real_or(es, ep, "neutral_pulse_us", e.neutral_pulse_us);
  e.forward_start_pulse_us =
      r.any_real_or(es, ep, "forward_start_pulse_us", e.forward_start_pulse_us);
  e.forward_max_pulse_us = r.any_real_or(es, ep, "forward_max_pulse_us", e.forward_max_pulse_us);
  e.forward_max_speed_mps = r.any_real_or(es, ep, "forward_max_speed_mps", e.forward_max_speed_mps);
  e.reverse_start_pulse_us =
      r.any_real_or(es, ep, "reverse_start_pulse_us", e.reverse_start_pulse_us);
  e.reverse_max_pulse_us = r.any_real_or(es, ep, "reverse_max_pulse_us", e.reverse_max_pulse_us);
  e.reverse_max_speed_mps = r.any_real_or(es, ep, "reverse_max_speed_mps", e.reverse_max_speed_mps);
  e.speed_deadband_mps = r.any_real_or(es, ep, "speed_deadband_mps", e.speed_deadband_mps);
  e.brake_before_reverse = r.flag_or(es, ep, "brake_before_reverse", e.brake_before_reverse);
  e.brake_pulse_us = r.any_real_or(es, ep, "brake_pulse_us", e.brake_pulse_us);
  e.brake_s = r.any_real_or(es, ep, "brake_s", e.brake_s);
  e.neutral_dwell_s = r.any_real_or(es, ep, "neutral_dwell_s", e.neutral_dwell_s);
  e.max_accel_mps2 = r.any_real_or(es, ep, "max_accel_mps2", e.max_accel_mps2);
  e.max_decel_mps2 = r.any_real_or(es, ep, "max_decel_mps2", e.max_decel_mps2);
  e.arming_s = r.any_real_or(es, ep, "arming_s", e.arming_s);

  std::vector<Field> f = fields_of(st, sp,
                                   {"centre_pulse_us", "pulse_at_60_deg_us", "pulse_at_120_deg_us",
                                    "limit_deg", "max_rate_deg_per_s"});
  for (Field& x :
       fields_of(es, ep,
                 {"neutral_pulse_us", "forward_start_pulse_us", "forward_max_pulse_us",
                  "forward_max_speed_mps", "reverse_start_pulse_us", "reverse_max_pulse_us",
                  "reverse_max_speed_mps", "speed_deadband_mps", "brake_pulse_us", "brake_s",
                  "neutral_dwell_s", "max_accel_mps2", "max_decel_mps2", "arming_s"})) {
    f.push_back(x);
  }
  // Order rules name no single field: point at the pulse most likely mistyped.
  f.push_back({"esc pulses must be ordered", es, ep, "forward_start_pulse_us"});
  check_throwing(
      r, [&] { c.pwm.actuation.validate(); }, f, pwm, "pwm");
}

void read_vehicle_and_lane(const Reader& r, DaemonConfig& c, YAML::Node& vehicle_node,
                           YAML::Node& lane_node) {
  const YAML::Node& root = r.yaml().root();
  const std::string vp = "vehicle";
  vehicle_node = r.map(root, "", vp, config_keys::kVehicle, true);
  const YAML::Node& v = vehicle_node;
  model::LateralParams& car = c.vehicle;
  // model::validate() holds the ranges; read as plain numbers here.
  for (const char* k : {"mass_kg", "yaw_inertia_kgm2", "cornering_front_n_per_rad",
                        "cornering_rear_n_per_rad", "cg_to_front_m", "cg_to_rear_m"}) {
    r.value(v, vp, k);
  }
  car.mass_kg = r.any_real_or(v, vp, "mass_kg", 0.0);
  car.yaw_inertia_kgm2 = r.any_real_or(v, vp, "yaw_inertia_kgm2", 0.0);
  car.cornering_front_n_per_rad = r.any_real_or(v, vp, "cornering_front_n_per_rad", 0.0);
  car.cornering_rear_n_per_rad = r.any_real_or(v, vp, "cornering_rear_n_per_rad", 0.0);
  car.cg_to_front_m = r.any_real_or(v, vp, "cg_to_front_m", 0.0);
  car.cg_to_rear_m = r.any_real_or(v, vp, "cg_to_rear_m", 0.0);
  car.speed_mps = r.any_real_or(v, vp, "speed_mps", 0.0);  // 0: cruise speed, set later
  c.vehicle_length_m = r.real_or(v, vp, "length_m", 0.05, 10.0, c.vehicle_length_m);

  const std::string lp = "lane";
  lane_node = r.map(root, "", lp, config_keys::kLane, true);
  const YAML::Node& l = lane_node;
  LaneConfig& lane = c.lane;
  lane.width_m = r.real(l, lp, "width_m", 0.05, 10.0);
  lane.length_m = r.real_or(l, lp, "length_m", 0.1, 1e5, lane.length_m);
  lane.count = static_cast<int>(r.integer_or(l, lp, "count", 1, 127, lane.count));
  lane.lane0_centre_y_m = r.real_or(l, lp, "lane0_centre_y_m", -1e5, 1e5, lane.lane0_centre_y_m);
  lane.road_start_x_m = r.real_or(l, lp, "road_start_x_m", -1e5, 1e5, lane.road_start_x_m);
  lane.start_lane = static_cast<int>(r.integer_or(l, lp, "start_lane", 0, 126, lane.start_lane));
  if (lane.start_lane >= lane.count) {
    r.fail_key(l, lp, "start_lane",
               std::to_string(lane.start_lane) + " is outside the allowed range [0, " +
                   std::to_string(lane.count - 1) + "] (lane.count - 1)");
  }
  const std::string conv =
      r.choice_or(l, lp, "convention", {"model_y_left", "report_eq3"}, "model_y_left");
  lane.convention = conv == "report_eq3" ? estimation::LateralConvention::kReportEq3
                                         : estimation::LateralConvention::kModelYLeft;
}

void read_control(const Reader& r, DaemonConfig& c, const YAML::Node& vehicle_node) {
  const YAML::Node& root = r.yaml().root();
  const std::string p = "control";
  const YAML::Node ctl = r.map(root, "", p, config_keys::kControl, true);
  ControlConfig& k = c.control;
  k.sample_time_s = r.real(ctl, p, "sample_time_s", 1e-3, 1.0);
  const auto k0 = r.reals(ctl, p, "k0", 4, -1e6, 1e6);
  k.k0 << k0[0], k0[1], k0[2], k0[3];
  const auto q = r.reals(ctl, p, "q_diag", 4, 0.0, 1e9);
  k.q_diag << q[0], q[1], q[2], q[3];
  k.r = r.reals(ctl, p, "r_diag", 1, 1e-9, 1e9)[0];
  k.learning_samples =
      static_cast<int>(r.integer_or(ctl, p, "learning_samples", 1, 1000000, k.learning_samples));
  k.learner.epsilon = r.real_or(ctl, p, "epsilon", 1e-15, 1e3, k.learner.epsilon);
  k.learner.max_iterations = static_cast<int>(
      r.integer_or(ctl, p, "max_iterations", 1, adp::StateFeedbackLearner<4, 1>::kMaxIterations,
                   k.learner.max_iterations));
  k.learner.rank_tolerance =
      r.real_or(ctl, p, "rank_tolerance", 1e-16, 1e-2, k.learner.rank_tolerance);
  k.fallback_to_nearest_learned =
      r.flag_or(ctl, p, "fallback_to_nearest_learned", k.fallback_to_nearest_learned);
  k.learn = r.flag_or(ctl, p, "learn", k.learn);
  const double top = c.pwm.actuation.esc.forward_max_speed_mps;
  k.cruise_speed_mps = r.real_or(ctl, p, "cruise_speed_mps", 0.01, top, k.cruise_speed_mps);
  k.follow_speed_mps = r.real_or(ctl, p, "follow_speed_mps", 0.01, top, k.follow_speed_mps);
  const double limit_rad = c.pwm.actuation.steering.limit_deg * kPi / 180.0;
  k.max_steering_rad = r.real_or(ctl, p, "max_steering_rad", 1e-3, limit_rad,
                                 std::min(k.max_steering_rad, limit_rad));

  k.feedback = r.choice_or(ctl, p, "feedback", {"state", "output"}, "state") == "output"
                   ? ControlConfig::Feedback::kOutput
                   : ControlConfig::Feedback::kState;
  const std::string op = "control.output_feedback";
  const YAML::Node of = r.map(ctl, p, "output_feedback",
                              {"k0", "epsilon", "max_iterations", "rank_tolerance"}, false);
  OutputFeedbackConfig& o = k.output_feedback;
  if (has(of, "k0")) {
    const auto v = r.reals(of, op, "k0", OutputFeedbackConfig::kGainSize, -1e6, 1e6);
    for (int i = 0; i < OutputFeedbackConfig::kGainSize; ++i) {
      o.k0(0, i) = v[static_cast<std::size_t>(i)];
    }
    o.has_k0 = true;
  }
  o.learner.epsilon = r.real_or(of, op, "epsilon", 1e-15, 1e3, o.learner.epsilon);
  o.learner.max_iterations = static_cast<int>(
      r.integer_or(of, op, "max_iterations", 1, OutputFeedbackConfig::Learner::kMaxIterations,
                   o.learner.max_iterations));
  o.learner.rank_tolerance =
      r.real_or(of, op, "rank_tolerance", 1e-16, 1e-2, o.learner.rank_tolerance);

  if (has(ctl, "speed_bin_edges_mps")) {
    k.speed_bin_edges_mps = r.reals(ctl, p, "speed_bin_edges_mps", -1, 0.0, 100.0);
  }
  const auto& edges = k.speed_bin_edges_mps;
  const std::string rule = "allowed: 2.." + std::to_string(kMaxSpeedBins + 1) +
                           " strictly increasing edges >= 0 whose range covers cruise_speed_mps "
                           "and follow_speed_mps";
  if (edges.size() < 2 || edges.size() > kMaxSpeedBins + 1) {
    r.fail_key(ctl, p, "speed_bin_edges_mps",
               "has " + std::to_string(edges.size()) + " edges; " + rule);
  }
  for (std::size_t i = 1; i < edges.size(); ++i) {
    if (!(edges[i] > edges[i - 1])) {
      std::ostringstream s;
      s << "edge " << i << " (" << edges[i] << ") is not above edge " << i - 1 << " ("
        << edges[i - 1] << "); " << rule;
      r.fail_key(ctl, p, "speed_bin_edges_mps", s.str());
    }
  }
  for (const auto& [name, speed] :
       {std::pair<const char*, double>{"cruise_speed_mps", k.cruise_speed_mps},
        {"follow_speed_mps", k.follow_speed_mps}}) {
    if (speed < edges.front() || speed > edges.back()) {
      std::ostringstream s;
      s << "the bins [" << edges.front() << ", " << edges.back() << "] do not cover " << name
        << " = " << speed << "; " << rule;
      r.fail_key(ctl, p, "speed_bin_edges_mps", s.str());
    }
  }

  // The car's model: t_s is the loop's; the nominal speed defaults to the cruise speed.
  c.vehicle.sample_time_s = k.sample_time_s;
  if (!has(vehicle_node, "speed_mps")) {
    c.vehicle.speed_mps = k.cruise_speed_mps;
  }
  std::vector<Field> vf =
      fields_of(vehicle_node, "vehicle",
                {"mass_kg", "yaw_inertia_kgm2", "cornering_front_n_per_rad",
                 "cornering_rear_n_per_rad", "cg_to_front_m", "cg_to_rear_m", "speed_mps"});
  vf.push_back({"sample_time_s", ctl, p, "sample_time_s"});
  check_message(r, model::validate(c.vehicle), vf, vehicle_node, "vehicle");

  const std::string ep = "exploration";
  const YAML::Node ex = r.map(root, "", ep, config_keys::kExploration, true);
  adp::ExplorationConfig& x = k.exploration;
  x.amplitude = r.real(ex, ep, "amplitude_rad", 0.0, 1.0);
  x.omega_min_rad_s = r.any_real_or(ex, ep, "omega_min_rad_s", x.omega_min_rad_s);
  x.omega_max_rad_s = r.any_real_or(ex, ep, "omega_max_rad_s", x.omega_max_rad_s);
  r.value(ex, ep, "omega_min_rad_s");
  r.value(ex, ep, "omega_max_rad_s");
  x.count = static_cast<int>(r.integer(ex, ep, "count", 1, adp::SumOfSinusoids::kMaxSinusoids));
  x.seed = r.yaml().unsigned_integer(ex, ep, "seed");
  std::vector<Field> xf = {{"amplitude", ex, ep, "amplitude_rad"},
                           {"omega_min_rad_s", ex, ep, "omega_min_rad_s"},
                           {"omega_max_rad_s", ex, ep, "omega_max_rad_s"},
                           {"count", ex, ep, "count"},
                           {"sample time", ctl, p, "sample_time_s"}};
  check_message(r, adp::validate(x, k.sample_time_s), xf, ex, ep);
}

// safety.plausibility: [min, max] pairs for the map, limits between fixes, the road margin.
void read_plausibility(const Reader& r, const YAML::Node& s, DaemonConfig& c) {
  const std::string pp = "safety.plausibility";
  const YAML::Node n =
      r.map(s, "safety", "plausibility",
            {"map_x_m", "map_y_m", "max_speed_mps", "max_jump_m", "off_road_m", "hold_us"}, false);
  safety::PlausibilityConfig& v = c.safety.plausibility;
  constexpr double kMapLimit = 1e5;  // m: Marvelmind maps are tens of metres
  for (const char* key : {"map_x_m", "map_y_m"}) {
    if (!has(n, key)) {
      continue;
    }
    const std::vector<double> b = r.reals(n, pp, key, 2, -kMapLimit, kMapLimit);
    if (!(b[0] < b[1])) {
      r.fail_key(n, pp, key, "must be [min, max] with min < max (m)");
    }
    (std::string(key) == "map_x_m" ? v.map_x_min_m : v.map_y_min_m) = b[0];
    (std::string(key) == "map_x_m" ? v.map_x_max_m : v.map_y_max_m) = b[1];
  }
  v.max_speed_mps = r.real_or(n, pp, "max_speed_mps", 0.01, 20.0, v.max_speed_mps);
  v.max_jump_m = r.real_or(n, pp, "max_jump_m", 0.01, 100.0, v.max_jump_m);
  v.off_road_m = r.real_or(n, pp, "off_road_m", 0.0, 100.0, v.off_road_m);
  v.hold_us = r.integer_or(n, pp, "hold_us", 0, 60'000'000, v.hold_us);
  const std::string invalid = safety::validate(v, "");  // the core's own contract, as a guard
  if (!invalid.empty()) {
    r.fail_key(n.IsDefined() ? n : s, pp, invalid.substr(0, invalid.find(':')),
               invalid.substr(invalid.find(':') + 2));
  }
  // The lanes must lie on the map, or every fix on the road would be a fault.
  const double side = c.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  for (int lane : {0, c.lane.count - 1}) {
    const double y = c.lane.lane0_centre_y_m + side * lane * c.lane.width_m;
    if (y < v.map_y_min_m || y > v.map_y_max_m) {
      r.fail_key(n.IsDefined() ? n : s, pp, "map_y_m",
                 "lane " + std::to_string(lane) + "'s centre y = " + std::to_string(y) +
                     " m is outside the map: widen map_y_m or fix lane.lane0_centre_y_m");
    }
  }
}

void read_safety(const Reader& r, DaemonConfig& c) {
  const std::string p = "safety";
  const YAML::Node s =
      r.map(r.yaml().root(), "", p,
            {"gap", "manoeuvre", "position_stale_us", "overrun_streak_limit", "i2c_failure_limit",
             "on_fault", "engage_on_start", "command_timeout_us", "plausibility"},
            false);
  SafetyConfig& v = c.safety;
  safety::ManoeuvreConfig& m = v.manoeuvre;
  const std::string gp = "safety.gap";
  const YAML::Node g =
      r.map(s, p, "gap",
            {"headway_s", "standstill_m", "max_age_us", "max_future_us", "forget_after_us"}, false);
  m.gap.headway_s = r.any_real_or(g, gp, "headway_s", m.gap.headway_s);
  m.gap.standstill_m = r.any_real_or(g, gp, "standstill_m", m.gap.standstill_m);
  m.gap.max_age_us = r.any_integer_or(g, gp, "max_age_us", m.gap.max_age_us);
  m.gap.max_future_us = r.any_integer_or(g, gp, "max_future_us", m.gap.max_future_us);
  m.gap.forget_after_us = r.any_integer_or(g, gp, "forget_after_us", m.gap.forget_after_us);
  const std::string mp = "safety.manoeuvre";
  const YAML::Node mn = r.map(s, p, "manoeuvre",
                              {"start_margin_m", "converged_x1_m", "converged_x3_rad", "dwell_s",
                               "request_wait_s", "follow_after_abort"},
                              false);
  m.start_margin_m = r.any_real_or(mn, mp, "start_margin_m", m.start_margin_m);
  m.converged_x1_m = r.any_real_or(mn, mp, "converged_x1_m", m.converged_x1_m);
  m.converged_x3_rad = r.any_real_or(mn, mp, "converged_x3_rad", m.converged_x3_rad);
  m.dwell_s = r.any_real_or(mn, mp, "dwell_s", m.dwell_s);
  m.request_wait_s = r.any_real_or(mn, mp, "request_wait_s", m.request_wait_s);
  m.follow_after_abort = r.flag_or(mn, mp, "follow_after_abort", m.follow_after_abort);
  m.lane_count = c.lane.count;  // one source: lane.count
  std::vector<Field> f = fields_of(
      g, gp, {"headway_s", "standstill_m", "max_age_us", "max_future_us", "forget_after_us"});
  for (Field& x : fields_of(
           mn, mp,
           {"start_margin_m", "converged_x1_m", "converged_x3_rad", "dwell_s", "request_wait_s"})) {
    f.push_back(x);
  }
  check_message(r, safety::validate(m, ""), f, s.IsDefined() ? s : r.yaml().root(), p);
  if (m.converged_x1_m >= 0.5 * c.lane.width_m) {
    r.fail_key(mn.IsDefined() ? mn : s, mp, "converged_x1_m",
               "must be below half the lane width (" + std::to_string(0.5 * c.lane.width_m) +
                   " m); allowed (0, lane.width_m / 2)");
  }

  v.position_stale_us =
      r.integer_or(s, p, "position_stale_us", 1000, 10'000'000, v.position_stale_us);
  v.overrun_streak_limit =
      static_cast<int>(r.integer_or(s, p, "overrun_streak_limit", 1, 1000, v.overrun_streak_limit));
  v.i2c_failure_limit =
      static_cast<int>(r.integer_or(s, p, "i2c_failure_limit", 1, 1000, v.i2c_failure_limit));
  v.on_fault = r.choice_or(s, p, "on_fault", {"hold", "exit"}, "hold") == "exit"
                   ? SafetyConfig::OnFault::kExit
                   : SafetyConfig::OnFault::kHold;
  v.engage_on_start = r.flag_or(s, p, "engage_on_start", v.engage_on_start);
  v.command_timeout_us =
      r.integer_or(s, p, "command_timeout_us", 0, 60'000'000, v.command_timeout_us);
  read_plausibility(r, s, c);
}

void read_estimator(const Reader& r, DaemonConfig& c) {
  const std::string p = "estimator";
  const std::initializer_list<const char*> keys = {
      "position_std_m",         "yaw_rate_std_radps",
      "heading_std_rad",        "accel_noise_mps2",
      "yaw_accel_noise_radps2", "position_walk_std_m",
      "initial_heading_rad",    "initial_heading_std_rad",
      "initial_speed_std_mps",  "initial_yaw_rate_std_radps",
      "position_gate_chi2",     "max_consecutive_gated",
      "max_sample_lag_us",      "fix_stale_limit_us",
      "max_predict_step_s",     "gyro_z_sign"};
  const YAML::Node e = r.map(r.yaml().root(), "", p, keys, false);
  estimation::PoseFilterConfig& f = c.estimator;
  f.position_std_m = r.any_real_or(e, p, "position_std_m", f.position_std_m);
  f.yaw_rate_std_radps = r.any_real_or(e, p, "yaw_rate_std_radps", f.yaw_rate_std_radps);
  f.heading_std_rad = r.any_real_or(e, p, "heading_std_rad", f.heading_std_rad);
  f.accel_noise_mps2 = r.any_real_or(e, p, "accel_noise_mps2", f.accel_noise_mps2);
  f.yaw_accel_noise_radps2 =
      r.any_real_or(e, p, "yaw_accel_noise_radps2", f.yaw_accel_noise_radps2);
  f.position_walk_std_m = r.any_real_or(e, p, "position_walk_std_m", f.position_walk_std_m);
  f.initial_heading_rad = r.any_real_or(e, p, "initial_heading_rad", f.initial_heading_rad);
  f.initial_heading_std_rad =
      r.any_real_or(e, p, "initial_heading_std_rad", f.initial_heading_std_rad);
  f.initial_speed_std_mps = r.any_real_or(e, p, "initial_speed_std_mps", f.initial_speed_std_mps);
  f.initial_yaw_rate_std_radps =
      r.any_real_or(e, p, "initial_yaw_rate_std_radps", f.initial_yaw_rate_std_radps);
  f.position_gate_chi2 = r.any_real_or(e, p, "position_gate_chi2", f.position_gate_chi2);
  f.max_consecutive_gated = static_cast<int>(
      r.integer_or(e, p, "max_consecutive_gated", -1000000, 1000000, f.max_consecutive_gated));
  f.max_sample_lag_us = r.any_integer_or(e, p, "max_sample_lag_us", f.max_sample_lag_us);
  f.fix_stale_limit_us = r.any_integer_or(e, p, "fix_stale_limit_us", f.fix_stale_limit_us);
  f.max_predict_step_s = r.any_real_or(e, p, "max_predict_step_s", f.max_predict_step_s);
  f.gyro_z_sign = r.any_real_or(e, p, "gyro_z_sign", f.gyro_z_sign);
  f.lateral_convention = c.lane.convention;  // one source: lane.convention
  check_message(r, estimation::validate(f), fields_of(e, p, keys),
                e.IsDefined() ? e : r.yaml().root(), p);
}

void read_telemetry(const Reader& r, DaemonConfig& c) {
  const std::string p = "telemetry";
  const YAML::Node t = r.map(r.yaml().root(), "", p,
                             {"url", "outputs", "inputs", "limits", "handle_batch", "auth"}, false);
  telemetry::TelemetryConfig& v = c.telemetry;
  v.url = r.string_or(t, p, "url", false, v.url);
  v.handle_batch = static_cast<int>(r.integer_or(t, p, "handle_batch", 1, 100000, v.handle_batch));
  std::vector<Field> f = {{"telemetry.url", t, p, "url"}};

  const YAML::Node outs =
      r.map(t, p, "outputs",
            {"vehicle_state", "actuator_command", "adp_status", "gap_status", "health"}, false);
  for (std::size_t i = 0; i < telemetry::kOutputCount; ++i) {
    const std::string name = telemetry::to_string(static_cast<telemetry::Output>(i));
    const std::string op = p + ".outputs." + name;
    const YAML::Node o =
        r.map(outs, p + ".outputs", name, {"name", "max_rate_hz", "enabled"}, false);
    auto& out = v.outputs[i];
    out.name = r.string_or(o, op, "name", true, out.name);
    out.max_rate_hz = r.any_real_or(o, op, "max_rate_hz", out.max_rate_hz);
    out.enabled = r.flag_or(o, op, "enabled", out.enabled);
    f.push_back({op + ".max_rate_hz", o, op, "max_rate_hz"});
    f.push_back({op + ":", o, op, "name"});
  }
  const YAML::Node ins = r.map(t, p, "inputs", {"neighbours", "command", "depth", "leader"}, false);
  for (std::size_t i = 0; i < telemetry::kInputCount; ++i) {
    const std::string name = telemetry::to_string(static_cast<telemetry::Input>(i));
    v.inputs[i] = r.string_or(ins, p + ".inputs", name, true, v.inputs[i]);
    f.push_back({p + ".inputs." + name, ins, p + ".inputs", name});
  }
  const std::string lp = p + ".limits";
  const std::initializer_list<const char*> limit_keys = {
      "own_vehicle_id",        "known_vehicle_ids",  "known_roadside_ids", "lane_count",
      "max_abs_position_m",    "max_abs_speed_mps",  "max_abs_accel_mps2", "max_depth_range_m",
      "max_age_us_neighbours", "max_age_us_command", "max_age_us_depth",   "max_age_us_leader",
      "max_future_us",         "max_rate_hz"};
  const YAML::Node l = r.map(t, p, "limits", limit_keys, false);
  telemetry::InboundLimits& lim = v.limits;
  const long max_id = std::numeric_limits<std::int32_t>::max();
  lim.own_vehicle_id = static_cast<std::int32_t>(
      r.integer_or(l, lp, "own_vehicle_id", 0, max_id, lim.own_vehicle_id));
  std::vector<int> ids(lim.known_vehicle_ids.begin(), lim.known_vehicle_ids.end());
  ids = r.integers_or(l, lp, "known_vehicle_ids", 0, max_id, ids);
  lim.known_vehicle_ids.assign(ids.begin(), ids.end());
  ids.assign(lim.known_roadside_ids.begin(), lim.known_roadside_ids.end());
  ids = r.integers_or(l, lp, "known_roadside_ids", 0, max_id, ids);
  lim.known_roadside_ids.assign(ids.begin(), ids.end());
  for (const std::int32_t id : lim.known_vehicle_ids) {
    if (id == lim.own_vehicle_id) {
      r.fail_key(l, lp, "known_vehicle_ids",
                 "contains own_vehicle_id " + std::to_string(id) +
                     "; allowed: ids other than own_vehicle_id");
    }
  }
  lim.lane_count = static_cast<int>(
      r.integer_or(l, lp, "lane_count", c.lane.count, 127, std::max(lim.lane_count, c.lane.count)));
  lim.max_abs_position_m = r.any_real_or(l, lp, "max_abs_position_m", lim.max_abs_position_m);
  lim.max_abs_speed_mps = r.any_real_or(l, lp, "max_abs_speed_mps", lim.max_abs_speed_mps);
  lim.max_abs_accel_mps2 = r.any_real_or(l, lp, "max_abs_accel_mps2", lim.max_abs_accel_mps2);
  lim.max_depth_range_m = r.any_real_or(l, lp, "max_depth_range_m", lim.max_depth_range_m);
  lim.max_age_us_neighbours =
      r.any_integer_or(l, lp, "max_age_us_neighbours", lim.max_age_us_neighbours);
  lim.max_age_us_command = r.any_integer_or(l, lp, "max_age_us_command", lim.max_age_us_command);
  lim.max_age_us_depth = r.any_integer_or(l, lp, "max_age_us_depth", lim.max_age_us_depth);
  lim.max_age_us_leader = r.any_integer_or(l, lp, "max_age_us_leader", lim.max_age_us_leader);
  lim.max_future_us = r.any_integer_or(l, lp, "max_future_us", lim.max_future_us);
  for (const char* k : limit_keys) {
    f.push_back({lp + "." + k, l, lp, k});
  }
  {  // issue 13 item 7: per input channel rate limits, {neighbours: .., command: .., ...}
    const std::string rp = lp + ".max_rate_hz";
    const YAML::Node rates =
        r.map(l, lp, "max_rate_hz", {"neighbours", "command", "depth", "leader"}, false);
    if (has(r.yaml().root(), "sim")) {
      // A simulator runs faster than real time: limits in messages per wall-clock second would
      // drop its scripted traffic. Off unless the file sets them.
      lim.max_rate_hz.fill(0.0);
    }
    for (std::size_t i = 0; i < telemetry::kInputCount; ++i) {
      const std::string name = telemetry::to_string(static_cast<telemetry::Input>(i));
      lim.max_rate_hz[i] = r.any_real_or(rates, rp, name, lim.max_rate_hz[i]);
      f.push_back({rp + "." + name, rates, rp, name});
    }
  }
  {  // issue 13 item 4: docs/authentication.md
    const std::string ap = p + ".auth";
    const std::initializer_list<const char*> auth_keys = {
        "enabled",        "key_file",           "sender_ids",
        "require_leader", "require_neighbours", "accept_unauthenticated_stop"};
    const YAML::Node a = r.map(t, p, "auth", auth_keys, false);
    telemetry::AuthConfig& au = v.auth;
    au.enabled = r.flag_or(a, ap, "enabled", au.enabled);
    au.key_file = r.string_or(a, ap, "key_file", false, au.key_file);
    std::vector<int> senders(au.sender_ids.begin(), au.sender_ids.end());
    senders = r.integers_or(a, ap, "sender_ids", 0, max_id, senders);
    au.sender_ids.assign(senders.begin(), senders.end());
    au.require_leader = r.flag_or(a, ap, "require_leader", au.require_leader);
    au.require_neighbours = r.flag_or(a, ap, "require_neighbours", au.require_neighbours);
    au.accept_unauthenticated_stop =
        r.flag_or(a, ap, "accept_unauthenticated_stop", au.accept_unauthenticated_stop);
    for (const char* k : auth_keys) {
      f.push_back({ap + "." + k, a, ap, k});
    }
  }
  f.push_back({"telemetry.handle_batch", t, p, "handle_batch"});
  check_message(r, telemetry::validate(v), f, t.IsDefined() ? t : r.yaml().root(), p);
}

void read_runtime_and_storage(const Reader& r, DaemonConfig& c) {
  const std::string p = "runtime";
  const YAML::Node rt =
      r.map(r.yaml().root(), "", p,
            {"realtime_policy", "lock_memory", "stack_prefault_bytes", "fifo_priority",
             "cpu_affinity", "health_rate_hz", "watchdog_margin"},
            false);
  RealtimeRequest& q = c.runtime.realtime;
  q.policy = r.choice_or(rt, p, "realtime_policy", {"enforce", "warn"}, "warn") == "enforce"
                 ? RealtimePolicy::kEnforce
                 : RealtimePolicy::kWarn;
  q.lock_memory = r.flag_or(rt, p, "lock_memory", q.lock_memory);
  q.stack_prefault_bytes =
      static_cast<std::size_t>(r.integer_or(rt, p, "stack_prefault_bytes", 0, 64L * 1024 * 1024,
                                            static_cast<long>(q.stack_prefault_bytes)));
  // 0 leaves the scheduler alone; 1..99 is SCHED_FIFO's range on Linux (sched(7)).
  q.fifo_priority = static_cast<int>(r.integer_or(rt, p, "fifo_priority", 0, 99, q.fifo_priority));
  q.cpu_affinity = r.integers_or(rt, p, "cpu_affinity", 0, 1023, q.cpu_affinity);
  {
    std::set<int> seen;
    for (const int cpu : q.cpu_affinity) {
      if (!seen.insert(cpu).second) {
        r.fail_key(rt, p, "cpu_affinity",
                   "lists CPU " + std::to_string(cpu) + " twice; allowed: distinct CPUs [0, 1023]");
      }
    }
  }
  const double loop_hz = 1.0 / c.control.sample_time_s;
  c.runtime.health_rate_hz =
      r.real_or(rt, p, "health_rate_hz", 0.01, loop_hz, c.runtime.health_rate_hz);
  c.runtime.watchdog_margin =
      r.real_or(rt, p, "watchdog_margin", 0.05, 0.9, c.runtime.watchdog_margin);

  const YAML::Node st =
      r.map(r.yaml().root(), "", "storage", {"gains_path", "output_gains_path"}, true);
  c.storage.gains_path = r.string(st, "storage", "gains_path", false);
  std::string dflt = c.storage.gains_path;
  const std::size_t dot = dflt.rfind('.');
  const std::size_t slash = dflt.rfind('/');
  if (dot != std::string::npos && dot > 0 && (slash == std::string::npos || dot > slash + 1)) {
    dflt.insert(dot, "-output");
  } else {
    dflt += "-output";
  }
  c.storage.output_gains_path = r.string_or(st, "storage", "output_gains_path", false, dflt);
  if (c.storage.output_gains_path == c.storage.gains_path) {
    r.fail_key(st, "storage", "output_gains_path",
               "must differ from gains_path (the two feedback modes keep separate gains)");
  }
}

void read_scenario(const DaemonConfig& c, const std::string& path, SimConfig& sim) {
  const YamlReader y(path);
  const Reader r(y);
  y.check_sections({"neighbours", "requests", "duration_s", "obstacles", "platoon_leader_id"});
  const YAML::Node& root = y.root();
  sim.scenario_path = path;
  sim.requests = read_requests(r, root, "requests");
  for (const ScheduledRequest& s : sim.requests) {
    if (s.after_learning && !c.control.learn) {
      r.fail_key(root, "", "requests",
                 "after_learning needs control.learn: true (no gain is ever learned)");
    }
  }
  if (has(root, "duration_s")) {
    sim.duration_s = r.real(root, "", "duration_s", 0.1, 86400.0);
  }
  sim.platoon_leader_id = -1;
  if (has(root, "platoon_leader_id")) {
    sim.platoon_leader_id = static_cast<std::int32_t>(
        r.integer(root, "", "platoon_leader_id", 0, std::numeric_limits<std::int32_t>::max()));
  }
  sim.obstacles.clear();
  if (has(root, "obstacles") && !root["obstacles"].IsNull()) {
    const YAML::Node obstacles = root["obstacles"];
    if (!obstacles.IsSequence()) {
      y.fail(key_node(root, "obstacles"), "obstacles", "must be a list of {lane, position_m}");
    }
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      const YAML::Node o = obstacles[i];
      const std::string op = "obstacles[" + std::to_string(i) + "]";
      if (!o.IsMap()) {
        y.fail(o, op, "must be a mapping {lane, position_m}");
      }
      r.check_keys(o, op, {"lane", "position_m"});
      SimObstacle ob;
      ob.lane = static_cast<int>(r.integer(o, op, "lane", 0, c.lane.count - 1));
      ob.position_m = r.real(o, op, "position_m", -1.0e5, 1.0e5);
      sim.obstacles.push_back(ob);
    }
  }
  if (!has(root, "neighbours") || root["neighbours"].IsNull()) {
    return;
  }
  const YAML::Node list = root["neighbours"];
  if (!list.IsSequence()) {
    y.fail(key_node(root, "neighbours"), "neighbours",
           "must be a list of {id, lane, start_position_m, speed_profile, "
           "trigger_lateral_offset_m}");
  }
  const auto& lim = c.telemetry.limits;
  std::set<std::int32_t> ids;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node n = list[i];
    const std::string p = "neighbours[" + std::to_string(i) + "]";
    if (!n.IsMap()) {
      y.fail(n, p, "must be a mapping {id, lane, start_position_m, speed_profile, ...}");
    }
    r.check_keys(n, p,
                 {"id", "lane", "start_position_m", "speed_profile", "trigger_lateral_offset_m"});
    ScriptedNeighbour s;
    s.vehicle_id = static_cast<std::int32_t>(
        r.integer(n, p, "id", 0, std::numeric_limits<std::int32_t>::max()));
    bool known = false;
    for (const std::int32_t k : lim.known_vehicle_ids) {
      known = known || k == s.vehicle_id;
    }
    if (!known || !ids.insert(s.vehicle_id).second) {
      std::string list_text;
      for (const std::int32_t k : lim.known_vehicle_ids) {
        list_text += (list_text.empty() ? "" : ", ") + std::to_string(k);
      }
      r.fail_key(n, p, "id",
                 std::to_string(s.vehicle_id) +
                     " is used twice or not in telemetry.limits.known_vehicle_ids; allowed: "
                     "distinct ids of [" +
                     list_text + "]");
    }
    s.lane = static_cast<int>(r.integer(n, p, "lane", 0, c.lane.count - 1));
    s.start_position_m =
        r.real(n, p, "start_position_m", -lim.max_abs_position_m, lim.max_abs_position_m);
    s.trigger_lateral_offset_m =
        r.real_or(n, p, "trigger_lateral_offset_m", 0.0, c.lane.width_m, 0.0);
    const YAML::Node prof = r.value(n, p, "speed_profile");
    const std::string pp = p + ".speed_profile";
    if (!prof.IsSequence() || prof.size() == 0) {
      r.fail_key(n, p, "speed_profile",
                 "must be a non-empty list of [time_s, speed_mps] knots, times increasing");
    }
    for (std::size_t k = 0; k < prof.size(); ++k) {
      const YAML::Node knot = prof[k];
      const std::string kp = pp + "[" + std::to_string(k) + "]";
      double t = 0.0, v = 0.0;
      std::ostringstream allowed;
      allowed << "allowed: [time_s >= 0 increasing, speed_mps in [0, " << lim.max_abs_speed_mps
              << "]]";
      if (!knot.IsSequence() || knot.size() != 2 || !knot[0].IsScalar() || !knot[1].IsScalar() ||
          !YAML::convert<double>::decode(knot[0], t) ||
          !YAML::convert<double>::decode(knot[1], v) || !std::isfinite(t) || !std::isfinite(v)) {
        y.fail(knot, kp, "must be a pair [time_s, speed_mps]; " + allowed.str());
      }
      if (t < 0.0 || (!s.speed_profile.empty() && !(t > s.speed_profile.back().first))) {
        std::ostringstream m;
        m << "time " << t << " s is not after the previous knot's; " << allowed.str();
        y.fail(knot, kp, m.str());
      }
      if (v < 0.0 || v > lim.max_abs_speed_mps) {
        std::ostringstream m;
        m << "speed " << v << " m/s is out of range; " << allowed.str();
        y.fail(knot, kp, m.str());
      }
      s.speed_profile.emplace_back(t, v);
    }
    sim.neighbours.push_back(s);
  }
  if (sim.platoon_leader_id >= 0) {
    bool found = false;
    for (const ScriptedNeighbour& n : sim.neighbours) {
      found = found || n.vehicle_id == sim.platoon_leader_id;
    }
    if (!found) {
      r.fail_key(root, "", "platoon_leader_id",
                 std::to_string(sim.platoon_leader_id) +
                     " is not the id of one of this scenario's neighbours");
    }
  }
}

// A scenario's platoon_leader_id turns the platoon mode on with that leader.
void apply_scenario_platoon(DaemonConfig& c, const SimConfig& sim) {
  if (sim.platoon_leader_id >= 0) {
    c.platoon.enabled = true;
    c.platoon.leader_id = sim.platoon_leader_id;
  }
}

void read_sim(const Reader& r, DaemonConfig& c) {
  const std::string p = "sim";
  const YAML::Node s = r.map(r.yaml().root(), "", p, config_keys::kSim, false);
  if (!s.IsDefined()) {
    return;
  }
  SimConfig sim;
  const std::string form = r.choice_or(s, p, "discretisation", {"zoh", "euler"}, "zoh");
  model::parse_discretisation(form, &sim.plant);
  // The offline experiment's keys: checked with the same ranges as there, not used here.
  r.integer_or(s, p, "test_steps", 1, 1000000, 1);
  r.real_or(s, p, "measurement_noise_std", 0.0, 1.0, 0.0);
  sim.seed = r.seed_or(s, p, "seed", sim.seed);
  const double ts = c.control.sample_time_s;
  sim.physics_step_s = r.real_or(s, p, "physics_step_s", 1e-5, ts, ts / 8.0);
  const double ratio = ts / sim.physics_step_s;
  if (std::abs(ratio - std::round(ratio)) > kStepRatioTolerance * std::max(1.0, ratio)) {
    std::ostringstream m;
    m << "control.sample_time_s / physics_step_s = " << std::setprecision(12) << ratio
      << " is not an integer; allowed: sample_time_s / n for an integer n >= 1";
    r.fail_key(s, p, "physics_step_s", m.str());
  }
  sim.speed_time_constant_s =
      r.real_or(s, p, "speed_time_constant_s", 0.0, 10.0, sim.speed_time_constant_s);
  sim.initial_x1_m =
      r.real_or(s, p, "initial_x1_m", -c.lane.width_m, c.lane.width_m, sim.initial_x1_m);
  sim.initial_heading_rad =
      r.real_or(s, p, "initial_heading_rad", -0.5 * kPi, 0.5 * kPi, sim.initial_heading_rad);
  sim.position_rate_hz = r.real_or(s, p, "position_rate_hz", 0.1, 1000.0, sim.position_rate_hz);
  sim.imu_rate_hz = r.real_or(s, p, "imu_rate_hz", 0.1, 10000.0, sim.imu_rate_hz);
  sim.position_noise_m = r.real_or(s, p, "position_noise_m", 0.0, 1.0, sim.position_noise_m);
  sim.gyro_noise_radps = r.real_or(s, p, "gyro_noise_radps", 0.0, 10.0, sim.gyro_noise_radps);
  sim.position_latency_s = r.real_or(s, p, "position_latency_s", 0.0, 1.0, sim.position_latency_s);
  sim.learning_state =
      r.choice_or(s, p, "learning_state", {"estimate", "truth"}, "estimate") == "truth"
          ? SimConfig::LearningState::kTruth
          : SimConfig::LearningState::kEstimate;
  sim.neighbour_rate_hz = r.real_or(s, p, "neighbour_rate_hz", 0.1, 1000.0, sim.neighbour_rate_hz);
  sim.depth_rate_hz = r.real_or(s, p, "depth_rate_hz", 0.1, 1000.0, sim.depth_rate_hz);
  sim.depth_max_range_m = r.real_or(s, p, "depth_max_range_m", 0.1,
                                    c.telemetry.limits.max_depth_range_m, sim.depth_max_range_m);
  sim.duration_s = r.real_or(s, p, "duration_s", 0.1, 86400.0, sim.duration_s);
  if (has(s, "scenario")) {
    const std::string file = r.string(s, p, "scenario", false);
    const std::string path =
        file.front() == '/' ? file : directory_of(r.yaml().path()) + "/" + file;
    read_scenario(c, path, sim);
    apply_scenario_platoon(c, sim);
  }
  c.sim = sim;
}

}  // namespace

void load_scenario(const std::string& path, DaemonConfig& config) {
  if (!config.sim) {
    throw ConfigError(config.source_path + ": no `sim:` section, so no scenario can be loaded");
  }
  SimConfig sim = *config.sim;
  sim.neighbours.clear();
  sim.requests.clear();
  read_scenario(config, path, sim);
  apply_scenario_platoon(config, sim);
  config.sim = sim;
}

DaemonConfig load_daemon_config(const std::string& path) {
  const YamlReader y(path);
  const Reader r(y);
  y.check_sections(config_keys::kSections);
  DaemonConfig c;
  c.source_path = path;
  read_devices(r, c);
  read_pwm(r, c);  // before control: the steering limit and top speed bound control's keys
  YAML::Node vehicle_node, lane_node;
  read_vehicle_and_lane(r, c, vehicle_node, lane_node);
  read_control(r, c, vehicle_node);
  c.schedule = read_requests(r, y.root(), "schedule");
  for (const ScheduledRequest& s : c.schedule) {
    if (s.after_learning && !c.control.learn) {
      r.fail_key(y.root(), "", "schedule",
                 "after_learning needs control.learn: true (no gain is ever learned)");
    }
  }
  read_safety(r, c);
  {
    const std::string p = "depth";
    const YAML::Node n =
        r.map(y.root(), "", p,
              {"enabled", "obstacle_centre_m", "clear_left_m", "emergency_centre_m", "max_age_us"},
              false);
    DepthConfig& dc = c.depth;
    dc.enabled = r.flag_or(n, p, "enabled", dc.enabled);
    dc.obstacle_centre_m = r.real_or(n, p, "obstacle_centre_m", 0.01, 100.0, dc.obstacle_centre_m);
    dc.clear_left_m = r.real_or(n, p, "clear_left_m", 0.01, 100.0, dc.clear_left_m);
    dc.emergency_centre_m =
        r.real_or(n, p, "emergency_centre_m", 0.01, 100.0, dc.emergency_centre_m);
    dc.max_age_us = r.integer_or(n, p, "max_age_us", 1000, 10'000'000, dc.max_age_us);
  }
  {
    const std::string p = "platoon";
    const YAML::Node n = r.map(y.root(), "", p, config_keys::kPlatoon, false);
    PlatoonConfig& pc = c.platoon;
    pc.enabled = r.flag_or(n, p, "enabled", pc.enabled);
    pc.leader_id =
        static_cast<std::int32_t>(r.integer_or(n, p, "leader_id", 0, 2147483647, pc.leader_id));
    pc.leader_max_age_us =
        r.integer_or(n, p, "leader_max_age_us", 1000, 2'000'000, pc.leader_max_age_us);
    for (const auto& [key, field] :
         {std::pair<const char*, double*>{"standstill_m", &pc.standstill_m},
          {"headway_s", &pc.headway_s},
          {"gain_per_s", &pc.gain_per_s},
          {"max_speed_mps", &pc.max_speed_mps},
          {"max_accel_mps2", &pc.max_accel_mps2},
          {"max_decel_mps2", &pc.max_decel_mps2},
          {"max_steering_rad", &pc.max_steering_rad},
          {"min_distance_m", &pc.min_distance_m}}) {
      *field = r.any_real_or(n, p, key, *field);
    }
    // The ranges are PlatoonFollower's (runtime/platoon.hpp); its message names the field.
    check_message(r, validate(pc), fields_of(n, p, config_keys::kPlatoon), n, p);
    if (pc.enabled && !(pc.leader_id >= 0)) {
      r.fail_key(n, p, "leader_id", "must be >= 0");
    }
  }
  read_estimator(r, c);
  read_telemetry(r, c);
  read_runtime_and_storage(r, c);
  read_sim(r, c);
  r.check_no_bad_values();
  return c;
}

namespace {
const char* request_word(safety::Request q) {
  switch (q) {
    case safety::Request::kChangeLeft:
      return "left";
    case safety::Request::kChangeRight:
      return "right";
    case safety::Request::kCancel:
      return "cancel";
    case safety::Request::kNone:
      break;
  }
  return "none";
}

void describe_requests(std::ostringstream& o, const std::vector<ScheduledRequest>& list) {
  for (const ScheduledRequest& s : list) {
    o << "    " << request_word(s.request) << " at " << s.time_s << " s after "
      << (s.after_learning ? "the first learned gain" : "the start") << "\n";
  }
}
}  // namespace

double bin_design_speed(const DaemonConfig& c, int bin) {
  const std::vector<double>& e = c.control.speed_bin_edges_mps;
  const double lo = e[static_cast<std::size_t>(bin)], hi = e[static_cast<std::size_t>(bin) + 1];
  const bool last = static_cast<std::size_t>(bin) + 2 == e.size();
  for (const double v : {c.control.cruise_speed_mps, c.control.follow_speed_mps}) {
    if (v >= lo && (v < hi || (last && v <= hi))) {
      return v;
    }
  }
  return std::max(0.5 * (lo + hi), 0.01);  // the model divides by the speed
}

namespace {

// y = (x1, x3) of the lateral state: the outputs of output feedback.
Eigen::MatrixXd output_matrix() {
  Eigen::MatrixXd cm = Eigen::MatrixXd::Zero(2, 4);
  cm(0, 0) = 1.0;
  cm(1, 2) = 1.0;
  return cm;
}

}  // namespace

Eigen::MatrixXd output_feedback_theta(const DaemonConfig& c, double speed_mps) {
  model::LateralParams p = c.vehicle;
  p.speed_mps = speed_mps;
  const model::LateralModel m = model::zoh_lateral_model(p);
  return math::state_reconstruction(m.a, m.b, output_matrix(), OutputFeedbackConfig::kObservations)
      .theta;
}

// z_{k+1} = [u_k, u_{k−1}, y_k, y_{k−1}] with u_k = −K̃z_k and y_k = C·x_k = CΘ·z_k.
Eigen::MatrixXd output_feedback_closed_loop(const Eigen::MatrixXd& theta,
                                            const Eigen::Matrix<double, 1, 6>& k) {
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(6, 6);
  f.row(0) = -k;
  f(1, 0) = 1.0;
  f.block(2, 0, 2, 6) = output_matrix() * theta;
  f(4, 2) = 1.0;
  f(5, 3) = 1.0;
  return f;
}

Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize> output_feedback_k0(const DaemonConfig& c,
                                                                             int bin) {
  if (c.control.output_feedback.has_k0) {
    return c.control.output_feedback.k0;
  }
  return c.control.k0 * output_feedback_theta(c, bin_design_speed(c, bin));
}

const std::string& active_gains_path(const DaemonConfig& c) {
  return c.control.feedback == ControlConfig::Feedback::kOutput ? c.storage.output_gains_path
                                                                : c.storage.gains_path;
}

std::string describe(const DaemonConfig& c) {
  std::ostringstream o;
  o << std::setprecision(6);
  o << "configuration " << c.source_path << (c.sim ? " (simulator)" : " (car)") << "\n";
  const auto& d = c.devices;
  o << "devices:\n"
    << "  Marvelmind " << d.serial_device << " @ " << d.serial_baud << " Bd, hedgehog "
    << (d.hedgehog_address == 0 ? std::string("any") : std::to_string(d.hedgehog_address)) << "\n"
    << "  PCA9685 " << d.i2c_device << " address 0x" << std::hex << std::setw(2)
    << std::setfill('0') << static_cast<int>(d.pca9685_address) << std::dec << std::setfill(' ')
    << ", steering channel " << d.steering_channel << ", throttle channel " << d.throttle_channel
    << ", " << c.pwm.chip.frequency_hz << " Hz\n"
    << "  joystick " << (d.joystick_device.empty() ? std::string("none") : d.joystick_device)
    << "\n";
  const auto& k = c.control;
  o << "loop: t_s = " << k.sample_time_s << " s (" << 1.0 / k.sample_time_s << " Hz), health "
    << c.runtime.health_rate_hz << " Hz, realtime "
    << (c.runtime.realtime.policy == RealtimePolicy::kEnforce ? "enforce" : "warn")
    << ", SCHED_FIFO " << c.runtime.realtime.fifo_priority << ", mlockall "
    << (c.runtime.realtime.lock_memory ? "on" : "off") << "\n";
  o << "lane: " << c.lane.count << " lanes of " << c.lane.width_m << " m, start lane "
    << c.lane.start_lane << ", convention "
    << (c.lane.convention == estimation::LateralConvention::kModelYLeft ? "model_y_left"
                                                                        : "report_eq3")
    << "\n";
  o << "control: cruise " << k.cruise_speed_mps << " m/s, follow " << k.follow_speed_mps
    << " m/s, |u| <= " << k.max_steering_rad << " rad, learning "
    << (k.learn ? "on (" + std::to_string(k.learning_samples) + " samples per bin)"
                : std::string("off"))
    << "\n";
  o << "  K0 = [" << k.k0(0) << ", " << k.k0(1) << ", " << k.k0(2) << ", " << k.k0(3)
    << "], Q = diag(" << k.q_diag(0) << ", " << k.q_diag(1) << ", " << k.q_diag(2) << ", "
    << k.q_diag(3) << "), R = " << k.r << "\n";
  o << "  exploration: amplitude " << k.exploration.amplitude << " rad, " << k.exploration.count
    << " sinusoids in [" << k.exploration.omega_min_rad_s << ", " << k.exploration.omega_max_rad_s
    << "] rad/s (Nyquist " << kPi / k.sample_time_s << " rad/s)\n";
  o << "  speed bins (closed-loop spectral radius of K0 on the nominal ZOH model at the bin "
       "centre; < 1 is stable):\n";
  for (std::size_t i = 0; i + 1 < k.speed_bin_edges_mps.size(); ++i) {
    const double lo = k.speed_bin_edges_mps[i], hi = k.speed_bin_edges_mps[i + 1];
    model::LateralParams p = c.vehicle;
    p.speed_mps = std::max(0.5 * (lo + hi), 0.01);  // the model divides by the speed
    const model::LateralModel m = model::zoh_lateral_model(p);
    const Eigen::Matrix4d closed = m.a - m.b * k.k0;
    const double rho = math::spectral_radius(closed);
    o << "    bin " << i << " [" << lo << ", " << hi << ") m/s at " << p.speed_mps
      << " m/s: rho(A - B K0) = " << std::setprecision(10) << rho << std::setprecision(6)
      << (rho < 1.0 ? " (stable)" : " (NOT stable)") << "\n";
  }
  if (k.feedback == ControlConfig::Feedback::kOutput) {
    o << "  feedback: OUTPUT (Algorithm 4): y = (x1, x3), z = [u_k-1, u_k-2, y_k-1, y_k-2], "
         "Q_y = diag("
      << k.q_diag(0) << ", " << k.q_diag(2) << "); gains in " << c.storage.output_gains_path
      << "\n";
    for (std::size_t i = 0; i + 1 < k.speed_bin_edges_mps.size(); ++i) {
      const int bin = static_cast<int>(i);
      const double v = bin_design_speed(c, bin);
      const Eigen::Matrix<double, 1, 6> k0 = output_feedback_k0(c, bin);
      const double rho =
          math::spectral_radius(output_feedback_closed_loop(output_feedback_theta(c, v), k0));
      o << "    bin " << i << " at " << v << " m/s: K~0 = [";
      for (int j = 0; j < 6; ++j) {
        o << (j > 0 ? ", " : "") << k0(0, j);
      }
      o << "]" << (k.output_feedback.has_k0 ? "" : " (K0 Theta)")
        << ", rho of the z closed loop = " << std::setprecision(10) << rho << std::setprecision(6)
        << (rho < 1.0 ? " (stable)" : " (NOT stable)") << "\n";
    }
  } else {
    o << "  feedback: state (Algorithm 2); gains in " << c.storage.gains_path << "\n";
  }
  if (!c.schedule.empty()) {
    o << "  schedule:\n";
    describe_requests(o, c.schedule);
  }
  const auto& m = c.safety.manoeuvre;
  o << "safety: S = L + h v with L = " << m.gap.standstill_m << " m, h = " << m.gap.headway_s
    << " s; neighbour data stale after " << m.gap.max_age_us << " us; start margin "
    << m.start_margin_m << " m; converged |x1| <= " << m.converged_x1_m
    << " m, |x3| <= " << m.converged_x3_rad << " rad for " << m.dwell_s << " s\n"
    << "  position stale after " << c.safety.position_stale_us << " us, overrun streak "
    << c.safety.overrun_streak_limit << ", I2C failures " << c.safety.i2c_failure_limit
    << ", on fault " << (c.safety.on_fault == SafetyConfig::OnFault::kExit ? "exit" : "hold")
    << ", engage on start " << (c.safety.engage_on_start ? "yes" : "no") << ", command timeout "
    << (c.safety.command_timeout_us == 0 ? std::string("none")
                                         : std::to_string(c.safety.command_timeout_us) + " us")
    << "\n";
  const safety::PlausibilityConfig& pc = c.safety.plausibility;
  o << "  plausible fixes: x in [" << pc.map_x_min_m << ", " << pc.map_x_max_m << "] m, y in ["
    << pc.map_y_min_m << ", " << pc.map_y_max_m << "] m, within " << pc.max_jump_m << " m + "
    << pc.max_speed_mps << " m/s x dt of the previous fix; off road beyond " << pc.off_road_m
    << " m outside the outer lane edges; fault held " << pc.hold_us << " us\n";
  const PlatoonConfig& pl = c.platoon;
  if (pl.enabled) {
    o << "platoon: after a completed change follow leader " << pl.leader_id
      << " (leader_t): d = " << pl.standstill_m << " m + v * " << pl.headway_s
      << " s, k = " << pl.gain_per_s << " 1/s, speed <= " << pl.max_speed_mps << " m/s, accel "
      << pl.max_accel_mps2 << " / decel " << pl.max_decel_mps2 << " m/s^2, floor "
      << pl.min_distance_m << " m, leader stale after " << pl.leader_max_age_us << " us\n";
  } else {
    o << "platoon: off\n";
  }
  o << "telemetry: " << c.telemetry.url << "\n";
  for (std::size_t i = 0; i < telemetry::kOutputCount; ++i) {
    const auto& out = c.telemetry.outputs[i];
    o << "  " << telemetry::to_string(static_cast<telemetry::Output>(i)) << " -> " << out.name;
    if (!out.enabled) {
      o << " (disabled)";
    } else if (out.max_rate_hz > 0.0) {
      o << " <= " << out.max_rate_hz << " Hz";
    }
    o << "\n";
  }
  o << "storage: gains in " << c.storage.gains_path << ", output-feedback gains in "
    << c.storage.output_gains_path << "\n";
  if (c.sim) {
    const SimConfig& s = *c.sim;
    o << "sim: plant " << model::to_string(s.plant) << ", physics step " << s.physics_step_s
      << " s (" << static_cast<int>(std::lround(k.sample_time_s / s.physics_step_s))
      << " per tick), position " << s.position_rate_hz << " Hz (noise " << s.position_noise_m
      << " m), IMU " << s.imu_rate_hz << " Hz, learner fed the "
      << (s.learning_state == SimConfig::LearningState::kTruth ? "true state" : "estimate") << ", "
      << s.duration_s << " s\n";
    if (!s.scenario_path.empty()) {
      o << "  scenario " << s.scenario_path << ": " << s.neighbours.size() << " neighbours, "
        << s.requests.size() << " requests\n";
      for (const ScriptedNeighbour& n : s.neighbours) {
        o << "    vehicle " << n.vehicle_id << " lane " << n.lane
          << " from s = " << n.start_position_m << " m, speed " << n.speed_profile.front().second
          << " m/s";
        if (n.speed_profile.size() > 1) {
          o << " -> " << n.speed_profile.back().second
            << " m/s by t = " << n.speed_profile.back().first << " s";
        }
        if (n.trigger_lateral_offset_m > 0.0) {
          o << " (clock starts at " << n.trigger_lateral_offset_m << " m ego side offset)";
        }
        o << "\n";
      }
      describe_requests(o, s.requests);
    }
  }
  return o.str();
}

}  // namespace adpilot::runtime
