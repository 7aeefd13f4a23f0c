// The repository's configuration folder and whole-file reads, shared by the test files (one
// definition, so the unity build of a test executable sees no two).
#pragma once

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace adpilot::test {

// <source tree>/config: the shipped configurations (ADPILOT_SOURCE_DIR comes from
// adpilot_add_test).
inline std::string config_dir() {
  return std::string(ADPILOT_SOURCE_DIR) + "/config";
}

// The file's bytes; empty when it is missing or empty (for files a test polls or that the code
// under test may have removed).
inline std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The file's bytes; throws (failing the test with the path) when it cannot be opened.
inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw std::runtime_error("cannot open " + path);
  }
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace adpilot::test
