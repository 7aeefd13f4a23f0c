// Strict typed access to a YAML configuration file: unknown keys, missing keys, wrong types and
// out-of-range values all throw ConfigError("FILE:LINE: section.key: what, allowed range").
// A key or section written twice is refused when the file is loaded ("FILE:LINE: section.key: key
// 'key' duplicates line N"), as are keys that are not plain strings.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "adpilot/runtime/config_error.hpp"

namespace adpilot::runtime {

class YamlReader {
 public:
  // Loads and parses `path`; throws ConfigError when it cannot be read, is not valid YAML, repeats
  // a key within a mapping, has a key that is not a string, or is absurdly deep or large.
  explicit YamlReader(std::string path);

  const YAML::Node& root() const { return root_; }
  const std::string& path() const { return path_; }

  // The mapping `name` under the root (required), after checking that its keys are all in
  // `allowed`.
  YAML::Node section(const std::string& name, std::initializer_list<const char*> allowed) const;
  // Checks that the root has only the given top-level sections.
  void check_sections(std::initializer_list<const char*> allowed) const;
  // Checks that every key of the mapping `map` is in `allowed`; `prefix` is the mapping's dotted
  // path with a trailing '.' ("" for the root, whose keys are sections).
  void check_keys(const YAML::Node& map, const std::string& prefix,
                  std::initializer_list<const char*> allowed) const;

  double number(const YAML::Node& section, const std::string& section_name, const std::string& key,
                double lo, double hi) const;
  double number_or(const YAML::Node& section, const std::string& section_name,
                   const std::string& key, double lo, double hi, double fallback) const;
  long integer(const YAML::Node& section, const std::string& section_name, const std::string& key,
               long lo, long hi) const;
  std::uint64_t unsigned_integer(const YAML::Node& section, const std::string& section_name,
                                 const std::string& key) const;
  std::string text(const YAML::Node& section, const std::string& section_name,
                   const std::string& key, std::initializer_list<const char*> choices) const;
  // A sequence of exactly `size` numbers each in [lo, hi] (size < 0: any non-empty length).
  std::vector<double> numbers(const YAML::Node& section, const std::string& section_name,
                              const std::string& key, int size, double lo, double hi) const;

  [[noreturn]] void fail(const YAML::Node& at, const std::string& where,
                         const std::string& message) const;

 private:
  YAML::Node require(const YAML::Node& section, const std::string& section_name,
                     const std::string& key) const;
  std::string path_;
  YAML::Node root_;
};

}  // namespace adpilot::runtime
