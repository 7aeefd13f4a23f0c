// Editing a shipped configuration's text for a test, and the loader's error for a file: one
// definition for the configuration tests.
#pragma once

#include <catch2/catch.hpp>

#include <cstddef>
#include <string>

#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon_config.hpp"

namespace adpilot::test {

// `text` with the first `from` replaced by `to` (which must be there).
inline std::string replace_once(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}

// The 1-based line `needle` first appears on.
inline int line_of(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  REQUIRE(at != std::string::npos);
  int line = 1;
  for (std::size_t i = 0; i < at; ++i) {
    line += text[i] == '\n';
  }
  return line;
}

// What loading `path` throws as a ConfigError, or "no error".
inline std::string config_error_of(const std::string& path) {
  try {
    runtime::load_daemon_config(path);
  } catch (const runtime::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace adpilot::test
