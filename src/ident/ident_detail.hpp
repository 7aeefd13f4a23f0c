// Helpers shared by the identification units (output_error_window.cpp, output_error.cpp,
// window_learning.cpp). Private to src/ident.
#pragma once

#include <sstream>
#include <string>

namespace adpilot::ident::detail {

// At most three physical parameters are fitted (OutputErrorOptions::fit): the fixed capacity of
// the fit's parameter vectors.
constexpr int kMaxParams = 3;

// A number in refusal and summary texts: six significant digits.
inline std::string number(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

}  // namespace adpilot::ident::detail
