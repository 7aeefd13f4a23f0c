// Private helper of the telemetry sources: apply f to every per-channel lane of a tuple.
#pragma once

#include <tuple>

namespace adpilot::telemetry::detail {

template <class... L, class F>
void for_each_lane(std::tuple<L...>& lanes, F&& f) {
  std::apply([&f](auto&... lane) { (f(lane), ...); }, lanes);
}

}  // namespace adpilot::telemetry::detail
