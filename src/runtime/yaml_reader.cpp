// Strict typed access to YAML configuration files.
#include "adpilot/runtime/yaml_reader.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>

#include "bounded_read.hpp"

namespace adpilot::runtime {

namespace {
std::string range(double lo, double hi) {
  std::ostringstream s;
  s << "[" << lo << ", " << hi << "]";
  return s.str();
}

// A configuration nests 3 or 4 levels and has a few hundred nodes; these bounds only stop
// pathological files (an alias inside its own anchor is a cycle, nested aliases grow the tree
// exponentially while the text stays small).
constexpr int kMaxDepth = 64;
constexpr std::size_t kMaxNodes = 20000;

int line_of(const YAML::Node& n) {
  return n.Mark().line >= 0 ? n.Mark().line + 1 : 0;
}

std::string at_line(const YAML::Node& n) {
  return line_of(n) > 0 ? ":" + std::to_string(line_of(n)) : std::string();
}

std::string child(const std::string& where, const std::string& key) {
  return where.empty() ? key : where + "." + key;
}

// yaml-cpp keeps every pair of a mapping whose key repeats (iteration sees both, a lookup finds
// one of them), so a repeated key or section would silently hide the other value. Refuses
// repeated keys and keys that are not plain strings anywhere in the tree, naming both lines.
// Uses only API present in yaml-cpp 0.6 (Node iteration, Mark(), Scalar()).
void check_tree(const std::string& path, const YAML::Node& node, const std::string& where,
                int depth, std::size_t& nodes) {
  if (++nodes > kMaxNodes) {
    throw ConfigError(path + ": more than " + std::to_string(kMaxNodes) +
                      " YAML nodes (each alias use counted); a configuration has a few hundred");
  }
  if (depth > kMaxDepth) {
    throw ConfigError(path + at_line(node) + ": " + where + ": nested deeper than " +
                      std::to_string(kMaxDepth) + " levels (or an alias refers to itself)");
  }
  if (node.IsMap()) {
    std::map<std::string, int> seen;  // key -> its line
    for (const auto& item : node) {
      if (!item.first.IsScalar()) {
        throw ConfigError(path + at_line(item.first) + ": " +
                          (where.empty() ? "top level" : where) +
                          ": a key must be a plain string, not a " +
                          (item.first.IsMap()        ? "mapping"
                           : item.first.IsSequence() ? "list"
                                                     : "null"));
      }
      const std::string key = item.first.Scalar();
      const auto [first, inserted] = seen.emplace(key, line_of(item.first));
      if (!inserted) {
        throw ConfigError(path + at_line(item.first) + ": " + child(where, key) + ": key '" + key +
                          "' duplicates line " + std::to_string(first->second));
      }
      check_tree(path, item.second, child(where, key), depth + 1, nodes);
    }
  } else if (node.IsSequence()) {
    std::size_t i = 0;
    for (const auto& item : node) {
      check_tree(path, item, where + "[" + std::to_string(i++) + "]", depth + 1, nodes);
    }
  }
}
// A configuration or scenario file is a few KB; 1 MiB leaves room for any hand-written one.
constexpr std::size_t kMaxFileBytes = 1U << 20;

// Reads a configuration file with the same care as the gain file: O_NONBLOCK so that a FIFO
// without a writer (or a path such as /dev/stdin) cannot block the start, type and size taken
// from the opened descriptor, and never more than kMaxFileBytes + 1 bytes (/dev/zero).
std::string read_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    throw ConfigError(path + ": cannot open the configuration file: " + std::strerror(errno));
  }
  std::string error;
  std::string text;
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    error = std::string("cannot read the configuration file: ") + std::strerror(errno);
  } else if (!S_ISREG(st.st_mode)) {
    error = "cannot read the configuration file: not a regular file";
  } else if (static_cast<std::uint64_t>(st.st_size) > kMaxFileBytes) {
    error = "the configuration file is " + std::to_string(st.st_size) + " bytes, more than " +
            std::to_string(kMaxFileBytes);
  } else {
    // Sized from fstat: a 5 KB file costs a 5 KB buffer, not 1 MiB.
    detail::BoundedRead read =
        detail::read_bounded(fd, static_cast<std::size_t>(st.st_size), kMaxFileBytes);
    if (read.error != 0) {
      error = std::string("cannot read the configuration file: ") + std::strerror(read.error);
    } else if (read.over_limit) {
      error = "the configuration file is more than " + std::to_string(kMaxFileBytes) + " bytes";
    }
    text = std::move(read.text);
  }
  ::close(fd);
  if (!error.empty()) {
    throw ConfigError(path + ": " + error);
  }
  return text;
}
}  // namespace

YamlReader::YamlReader(std::string path) : path_(std::move(path)) {
  const std::string text = read_file(path_);
  try {
    root_ = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(path_ + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root_.IsMap()) {
    throw ConfigError(path_ + ": the top level must be a mapping of sections");
  }
  std::size_t nodes = 0;
  check_tree(path_, root_, "", 0, nodes);
}

void YamlReader::fail(const YAML::Node& at, const std::string& where,
                      const std::string& message) const {
  std::string line;
  if (at.IsDefined() && at.Mark().line >= 0) {
    line = ":" + std::to_string(at.Mark().line + 1);
  }
  throw ConfigError(path_ + line + ": " + where + ": " + message);
}

void YamlReader::check_sections(std::initializer_list<const char*> allowed) const {
  check_keys(root_, "", allowed);
}

void YamlReader::check_keys(const YAML::Node& map, const std::string& prefix,
                            std::initializer_list<const char*> allowed) const {
  for (const auto& item : map) {
    const std::string key = item.first.as<std::string>();
    bool known = false;
    std::string list;
    for (const char* a : allowed) {
      known = known || key == a;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    if (!known) {
      fail(item.first, prefix + key,
           std::string(prefix.empty() ? "unknown section" : "unknown key") + " (known: " + list +
               ")");
    }
  }
}

YAML::Node YamlReader::section(const std::string& name,
                               std::initializer_list<const char*> allowed) const {
  const YAML::Node node = root_[name];
  if (!node.IsDefined()) {
    throw ConfigError(path_ + ": " + name + ": missing section");
  }
  if (!node.IsMap()) {
    fail(node, name, "must be a mapping");
  }
  check_keys(node, name + ".", allowed);
  return node;
}

YAML::Node YamlReader::require(const YAML::Node& section, const std::string& section_name,
                               const std::string& key) const {
  const YAML::Node node = section[key];
  if (!node.IsDefined() || node.IsNull()) {
    fail(section, section_name + "." + key, "missing key");
  }
  return node;
}

double YamlReader::number(const YAML::Node& section, const std::string& section_name,
                          const std::string& key, double lo, double hi) const {
  const YAML::Node node = require(section, section_name, key);
  double v = 0.0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v)) {
    fail(node, section_name + "." + key,
         "'" + (node.IsScalar() ? node.Scalar() : "?") + "' is not a finite number; allowed " +
             range(lo, hi));
  }
  if (v < lo || v > hi) {
    std::ostringstream s;
    s << v << " is outside the allowed range " << range(lo, hi);
    fail(node, section_name + "." + key, s.str());
  }
  return v;
}

double YamlReader::number_or(const YAML::Node& section, const std::string& section_name,
                             const std::string& key, double lo, double hi, double fallback) const {
  if (!section[key].IsDefined()) {
    return fallback;
  }
  return number(section, section_name, key, lo, hi);
}

long YamlReader::integer(const YAML::Node& section, const std::string& section_name,
                         const std::string& key, long lo, long hi) const {
  const YAML::Node node = require(section, section_name, key);
  long v = 0;
  if (!node.IsScalar() || !YAML::convert<long>::decode(node, v)) {
    fail(node, section_name + "." + key,
         "'" + (node.IsScalar() ? node.Scalar() : "?") + "' is not an integer; allowed " +
             range(static_cast<double>(lo), static_cast<double>(hi)));
  }
  if (v < lo || v > hi) {
    fail(node, section_name + "." + key,
         std::to_string(v) + " is outside the allowed range " +
             range(static_cast<double>(lo), static_cast<double>(hi)));
  }
  return v;
}

std::uint64_t YamlReader::unsigned_integer(const YAML::Node& section,
                                           const std::string& section_name,
                                           const std::string& key) const {
  const YAML::Node node = require(section, section_name, key);
  unsigned long long v = 0;
  if (!node.IsScalar() || node.Scalar().find('-') != std::string::npos ||
      !YAML::convert<unsigned long long>::decode(node, v)) {
    fail(node, section_name + "." + key, "must be an integer >= 0");
  }
  return static_cast<std::uint64_t>(v);
}

std::string YamlReader::text(const YAML::Node& section, const std::string& section_name,
                             const std::string& key,
                             std::initializer_list<const char*> choices) const {
  const YAML::Node node = require(section, section_name, key);
  if (!node.IsScalar()) {
    fail(node, section_name + "." + key, "must be a string");
  }
  const std::string& v = node.Scalar();
  std::string list;
  for (const char* c : choices) {
    if (v == c) {
      return v;
    }
    list += (list.empty() ? "" : ", ") + std::string(c);
  }
  fail(node, section_name + "." + key, "'" + v + "' is not one of: " + list);
}

std::vector<double> YamlReader::numbers(const YAML::Node& section, const std::string& section_name,
                                        const std::string& key, int size, double lo,
                                        double hi) const {
  const YAML::Node node = require(section, section_name, key);
  const std::string where = section_name + "." + key;
  if (!node.IsSequence() || node.size() == 0) {
    fail(node, where, "must be a non-empty list of numbers");
  }
  if (size >= 0 && static_cast<int>(node.size()) != size) {
    fail(node, where,
         "has " + std::to_string(node.size()) + " entries, expected " + std::to_string(size));
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    double v = 0.0;
    const YAML::Node item = node[i];
    if (!item.IsScalar() || !YAML::convert<double>::decode(item, v) || !std::isfinite(v) ||
        v < lo || v > hi) {
      fail(item, where + "[" + std::to_string(i) + "]",
           "'" + (item.IsScalar() ? item.Scalar() : "?") +
               "' is not a finite number in the allowed range " + range(lo, hi));
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace adpilot::runtime
