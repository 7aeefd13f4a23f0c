// The section readers of the daemon's configuration: typed, range-checked access on top of
// YamlReader (file, line and key in every error), shared by daemon_config.cpp (the loader),
// config_hardware.cpp, config_control.cpp, config_io.cpp (one reader per section) and
// config_scenario.cpp and config_sim_effects.cpp (sim and scenarios). Private to src/runtime.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/config_keys.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/yaml_reader.hpp"
#include "adpilot/safety/manoeuvre.hpp"

namespace adpilot::runtime::config {

inline constexpr int kMaxSpeedBins = 16;  // the controller's per-bin arrays (control::Controller)
inline constexpr double kStepRatioTolerance = 1e-9;

inline std::string range_text(double lo, double hi) {
  std::ostringstream s;
  s << "[" << lo << ", " << hi << "]";
  return s.str();
}

// A key name → the YAML node where it is written (the key itself, so that the line is the
// key's even for block sequences), or the map when the key is absent.
inline YAML::Node key_node(const YAML::Node& map, const std::string& key) {
  if (map.IsDefined() && map.IsMap()) {
    for (const auto& item : map) {
      if (item.first.as<std::string>() == key) {
        return item.first;
      }
    }
  }
  return map;
}

inline std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

// An integer scalar; 0x-prefixed hexadecimal is parsed here rather than relying on the yaml-cpp
// version's stream conversion (I2C addresses are written in hex).
inline bool parse_long(const YAML::Node& node, long& v) {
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

inline bool has(const YAML::Node& map, const std::string& key) {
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
    y_.check_keys(node, path.empty() ? path : path + ".", allowed);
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

inline std::vector<Field> fields_of(const YAML::Node& map, const std::string& path,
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

inline void check_message(const Reader& r, const std::string& message,
                          const std::vector<Field>& fields, const YAML::Node& fallback,
                          const std::string& fallback_path) {
  if (!message.empty()) {
    r.raise(message, fields, fallback, fallback_path);
  }
}

inline safety::Request parse_request(const Reader& r, const YAML::Node& map,
                                     const std::string& path) {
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
inline std::vector<ScheduledRequest> read_requests(const Reader& r, const YAML::Node& parent,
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

inline std::string directory_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) {
    return ".";
  }
  return slash == 0 ? "/" : path.substr(0, slash);
}

// One reader per section (config_hardware.cpp, config_control.cpp, config_io.cpp): each reads its
// keys into `c`, range-checked, and validates the section with its owner's validate().
void read_devices(const Reader& r, DaemonConfig& c);
void read_pwm(const Reader& r, DaemonConfig& c);
void read_vehicle_and_lane(const Reader& r, DaemonConfig& c, YAML::Node& vehicle_node,
                           YAML::Node& lane_node);
void read_control(const Reader& r, DaemonConfig& c, const YAML::Node& vehicle_node);
void read_safety(const Reader& r, DaemonConfig& c);
void read_depth(const Reader& r, DaemonConfig& c);
void read_platoon(const Reader& r, DaemonConfig& c);
void read_estimator(const Reader& r, DaemonConfig& c);
void read_telemetry(const Reader& r, DaemonConfig& c);
void read_runtime_and_storage(const Reader& r, DaemonConfig& c);
// runtime.tick_sync and tick_margin_s, after the sim section (the default depends on it).
void read_tick_sync(const Reader& r, DaemonConfig& c);
// The simulator's section and its scenario file (config_scenario.cpp).
void read_sim(const Reader& r, DaemonConfig& c);
void read_scenario(const DaemonConfig& c, const std::string& path, SimConfig& sim);
// The sensor noise levels and effects of a `sim:` mapping (config_sim_effects.cpp).
void read_sim_effects(const Reader& r, const YAML::Node& m, const std::string& p, SimConfig& sim);
void apply_scenario_platoon(DaemonConfig& c, const SimConfig& sim);

}  // namespace adpilot::runtime::config
