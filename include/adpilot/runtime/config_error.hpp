// Configuration errors: every message names the file, the line, the key and the allowed range.
#pragma once

#include <stdexcept>
#include <string>

namespace adpilot::runtime {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace adpilot::runtime
