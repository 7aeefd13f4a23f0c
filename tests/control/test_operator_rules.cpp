// The operator rules (control::Engagement) and the depth camera's rules (control::DepthRules,
// Figs. 16-17) on their own, tick by tick, against the rules their headers state.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>

#include "adpilot/control/controller.hpp"
#include "adpilot/control/depth_rules.hpp"
#include "adpilot/control/engagement.hpp"

namespace {

using namespace adpilot;
using control::DepthRules;
using control::Engagement;
using control::OperatorInput;
using safety::Request;

constexpr std::int64_t kTickUs = 83'000;

}  // namespace

TEST_CASE("engage_on_start engages once the faults have been clear for kAutoReengageUs") {
  Engagement e(true);
  std::int64_t t = 0;
  e.update({}, 1, t);  // a fault: not engaged
  CHECK_FALSE(e.engaged());
  t += kTickUs;
  e.update({}, 0, t);  // clear from here
  const std::int64_t clear_from = t;
  while (t + kTickUs - clear_from < Engagement::kAutoReengageUs) {
    t += kTickUs;
    e.update({}, 0, t);
    REQUIRE_FALSE(e.engaged());
  }
  t += kTickUs;
  e.update({}, 0, t);
  CHECK(e.engaged());
  e.update({}, 4, t + kTickUs);  // any fault disengages at once
  CHECK_FALSE(e.engaged());
}

TEST_CASE("after DISENGAGE or an operator take-over only an explicit ENGAGE resumes") {
  Engagement e(true);
  OperatorInput engage;
  engage.engage = true;
  OperatorInput disengage;
  disengage.disengage = true;
  std::int64_t t = 0;
  e.update(engage, 0, t);
  REQUIRE(e.engaged());
  e.update(disengage, 0, t += kTickUs);
  CHECK_FALSE(e.engaged());
  for (int i = 0; i < 40; ++i) {  // 3.3 s of clear faults: no automatic re-engage
    e.update({}, 0, t += kTickUs);
    REQUIRE_FALSE(e.engaged());
  }
  e.update(engage, 1, t += kTickUs);  // an ENGAGE during a fault is not kept
  CHECK_FALSE(e.engaged());
  e.update(engage, 0, t += kTickUs);
  CHECK(e.engaged());
  e.require_operator();  // e.g. the filter re-initialised
  CHECK_FALSE(e.engaged());
  for (int i = 0; i < 40; ++i) {
    e.update({}, 0, t += kTickUs);
    REQUIRE_FALSE(e.engaged());
  }
}

TEST_CASE("an ENGAGE during a fault is refused with the faults named and never taken later") {
  // engage_on_start off (the car's shipped setting): only an ENGAGE engages.
  Engagement e(false);
  OperatorInput engage;
  engage.engage = true;
  std::int64_t t = 0;
  const std::uint32_t stale_and_silent =
      control::fault::kPositionStale | control::fault::kCommandTimeout;
  e.update(engage, stale_and_silent, t);
  CHECK_FALSE(e.engaged());
  CHECK(e.refused_faults() == stale_and_silent);
  e.update({}, stale_and_silent, t += kTickUs);
  CHECK(e.refused_faults() == 0);  // one refusal per ENGAGE
  for (int i = 0; i < 40; ++i) {   // the faults clear: the refused ENGAGE does not come back
    e.update({}, 0, t += kTickUs);
    REQUIRE_FALSE(e.engaged());
    REQUIRE(e.refused_faults() == 0);
  }
  e.update(engage, 0, t += kTickUs);
  CHECK(e.engaged());
  CHECK(e.refused_faults() == 0);
}

TEST_CASE("joystick presses count from the first state seen, e-stop held keeps it disengaged") {
  Engagement e(false);
  control::JoystickInput js;
  js.connected = true;
  js.engage_presses = 5;  // presses made before the controller saw the pad
  js.change_left_presses = 2;
  OperatorInput op;
  op.joystick = &js;
  std::int64_t t = 0;
  CHECK(e.update(op, 0, t) == Request::kNone);
  CHECK_FALSE(e.engaged());
  js.engage_presses = 6;
  CHECK(e.update(op, 0, t += kTickUs) == Request::kNone);
  CHECK(e.engaged());
  js.change_left_presses = 3;
  CHECK(e.update(op, 0, t += kTickUs) == Request::kChangeLeft);
  CHECK(e.update(op, 0, t += kTickUs) == Request::kNone);  // one press, one request
  js.change_right_presses = 1;
  CHECK(e.update(op, 0, t += kTickUs) == Request::kChangeRight);
  js.estop_held = true;
  e.update(op, 0, t += kTickUs);
  CHECK_FALSE(e.engaged());
  js.engage_presses = 7;  // engage while the e-stop is held: refused
  e.update(op, 0, t += kTickUs);
  CHECK_FALSE(e.engaged());
}

TEST_CASE(
    "depth rules: an obstacle with the left lane clear asks left once, stop in the new lane") {
  control::DepthConfig cfg;
  cfg.enabled = true;
  cfg.obstacle_centre_m = 1.0;
  cfg.clear_left_m = 1.5;
  cfg.emergency_centre_m = 0.8;
  cfg.max_age_us = 300'000;
  DepthRules rules(cfg);
  control::DepthReading r;
  r.valid = true;
  r.utime_us = 1'000'000;
  r.centre_m = 0.9;  // obstacle ahead
  r.left_m = 2.0;    // left clear
  DepthRules::Context c;
  c.now_epoch_us = 1'100'000;
  c.active = true;
  c.phase = safety::Phase::kKeepLane;
  c.target_lane = 0;
  c.current_lane = 0;

  SECTION("stale, non-finite, disabled or inactive: nothing") {
    DepthRules::Context late = c;
    late.now_epoch_us = r.utime_us + cfg.max_age_us + 1;
    CHECK(rules.step(r, late, Request::kNone).request == Request::kNone);
    control::DepthReading nan = r;
    nan.left_m = std::nan("");
    CHECK(rules.step(nan, c, Request::kNone).request == Request::kNone);
    DepthRules::Context manual = c;
    manual.active = false;
    CHECK(rules.step(r, manual, Request::kNone).request == Request::kNone);
    control::DepthConfig off = cfg;
    off.enabled = false;
    DepthRules disabled(off);
    CHECK(disabled.step(r, c, Request::kNone).request == Request::kNone);
  }
  SECTION("left blocked or obstacle far: no request") {
    control::DepthReading blocked = r;
    blocked.left_m = 1.5;  // not > clear_left_m
    CHECK(rules.step(blocked, c, Request::kNone).request == Request::kNone);
    control::DepthReading far = r;
    far.centre_m = 1.0;  // not < obstacle_centre_m
    CHECK(rules.step(far, c, Request::kNone).request == Request::kNone);
  }
  SECTION("the change, once; again after a refusal; the emergency stop in the new lane") {
    const DepthRules::Result first = rules.step(r, c, Request::kNone);
    CHECK(first.request == Request::kChangeLeft);
    CHECK(first.change_requested);
    CHECK(rules.step(r, c, Request::kNone).request == Request::kNone);  // once
    rules.refused();
    CHECK(rules.step(r, c, Request::kNone).request == Request::kChangeLeft);
    // The change under way: target lane 1, the car still nearest lane 0 — no stop yet.
    DepthRules::Context changing = c;
    changing.phase = safety::Phase::kChangeLane;
    changing.target_lane = 1;
    control::DepthReading close = r;
    close.centre_m = 0.5;
    CHECK_FALSE(rules.step(close, changing, Request::kNone).emergency_stop);
    DepthRules::Context arrived = changing;
    arrived.current_lane = 1;
    control::DepthReading near = r;
    near.centre_m = 0.8;  // not < emergency_centre_m
    CHECK_FALSE(rules.step(near, arrived, Request::kNone).emergency_stop);
    CHECK(rules.step(close, arrived, Request::kNone).emergency_stop);
    CHECK(rules.emergency_stop());
    control::DepthReading gone = r;
    gone.centre_m = 3.0;
    rules.step(gone, arrived, Request::kNone);
    CHECK(rules.emergency_stop());  // latched
    rules.acknowledge();
    CHECK_FALSE(rules.emergency_stop());
  }
  SECTION("an operator's request passes through and blocks the rule's change") {
    const DepthRules::Result res = rules.step(r, c, Request::kChangeRight);
    CHECK(res.request == Request::kChangeRight);
    CHECK_FALSE(res.change_requested);
  }
}
