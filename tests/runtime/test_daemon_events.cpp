// The daemon's log lines for the operator's view: a refused ENGAGE names every fault that
// refused it (the pre-arm checks), so the operator knows what to clear.
#include <catch2/catch.hpp>

#include <string>

#include "adpilot/control/controller.hpp"
#include "adpilot/runtime/daemon.hpp"

using Catch::Matchers::Contains;

TEST_CASE("a refused ENGAGE is logged with the name of each fault that refused it") {
  adpilot::runtime::DaemonEvent e;
  e.kind = adpilot::runtime::DaemonEvent::Kind::kEngageRefused;
  e.tick = 12;
  e.fault_bits = adpilot::control::fault::kPositionStale | adpilot::control::fault::kCommandTimeout;
  const std::string line = adpilot::runtime::to_string(e);
  CHECK_THAT(line, Contains("tick 12") && Contains("ENGAGE refused") &&
                       Contains("position stale") && Contains("command timeout"));
  e.fault_bits = adpilot::control::fault::kImplausiblePosition;
  CHECK_THAT(adpilot::runtime::to_string(e),
             Contains("implausible position") && !Contains("position stale"));
}
