// Plausibility of position fixes (see the header).
#include "adpilot/safety/fix_plausibility.hpp"

#include <cmath>
#include <cstdlib>

namespace adpilot::safety {

std::string validate(const PlausibilityConfig& c, const std::string& prefix) {
  auto bad = [&prefix](const char* key, const char* what) { return prefix + key + ": " + what; };
  const auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(c.map_x_min_m) || !finite(c.map_x_max_m) || !(c.map_x_min_m < c.map_x_max_m)) {
    return bad("map_x_m", "[min, max] with min < max, finite");
  }
  if (!finite(c.map_y_min_m) || !finite(c.map_y_max_m) || !(c.map_y_min_m < c.map_y_max_m)) {
    return bad("map_y_m", "[min, max] with min < max, finite");
  }
  if (!(c.max_speed_mps > 0.0 && c.max_speed_mps <= 20.0)) {
    return bad("max_speed_mps", "in (0, 20]");
  }
  if (!(c.max_jump_m > 0.0 && c.max_jump_m <= 100.0)) {
    return bad("max_jump_m", "in (0, 100]");
  }
  if (!(c.off_road_m >= 0.0 && c.off_road_m <= 100.0)) {
    return bad("off_road_m", "in [0, 100]");
  }
  if (c.hold_us < 0 || c.hold_us > 60'000'000) {
    return bad("hold_us", "in [0, 60000000]");
  }
  return "";
}

const char* to_string(FixVerdict v) noexcept {
  switch (v) {
    case FixVerdict::kPlausible:
      return "plausible";
    case FixVerdict::kOutsideMap:
      return "outside the map";
    case FixVerdict::kUnreachable:
      return "unreachable from the previous fix";
  }
  return "?";
}

FixVerdict FixPlausibility::check(std::int64_t utime_us, double x_m, double y_m) noexcept {
  const PlausibilityConfig& c = config_;
  FixVerdict v = FixVerdict::kPlausible;
  if (!(x_m >= c.map_x_min_m && x_m <= c.map_x_max_m && y_m >= c.map_y_min_m &&
        y_m <= c.map_y_max_m)) {
    v = FixVerdict::kOutsideMap;  // NaN fails every comparison
  } else {
    if (have_previous_) {
      const double dt_s = 1e-6 * std::fabs(static_cast<double>(utime_us - previous_us_));
      const double reach_m = c.max_jump_m + c.max_speed_mps * dt_s;
      if (std::hypot(x_m - previous_x_m_, y_m - previous_y_m_) > reach_m) {
        v = FixVerdict::kUnreachable;
      }
    }
    have_previous_ = true;
    previous_us_ = utime_us;
    previous_x_m_ = x_m;
    previous_y_m_ = y_m;
  }
  last_verdict_ = v;
  switch (v) {
    case FixVerdict::kPlausible:
      ++counters_.plausible;
      break;
    case FixVerdict::kOutsideMap:
      ++counters_.outside_map;
      last_implausible_us_ = utime_us;
      break;
    case FixVerdict::kUnreachable:
      ++counters_.unreachable;
      last_implausible_us_ = utime_us;
      break;
  }
  return v;
}

}  // namespace adpilot::safety
