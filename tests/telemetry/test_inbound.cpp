// The inbound side: each input type's validation (finite, in range, known codes and ids, fresh
// by utime), rejects counted by reason, bounded drains without allocation, and the whole path
// from an LCM publish through the telemetry thread to the loop's drain over memq://.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <lcm/lcm-cpp.hpp>
#include <limits>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/telemetry/inbound.hpp"
#include "adpilot/telemetry/telemetry.hpp"
#include "adpilot/telemetry/validate.hpp"
#include "telemetry/lcm_test_util.hpp"

using namespace std::chrono_literals;
using adpilot::telemetry::Inbound;
using adpilot::telemetry::InboundLimits;
using adpilot::telemetry::Input;
using adpilot::telemetry::Reject;
using adpilot::telemetry::TelemetryConfig;
using adpilot::telemetry::validate;

namespace {

constexpr std::int64_t kNow = 1'700'000'000'000'000;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

adpilot::neighbours_t good_neighbours() {
  adpilot::neighbours_t m{};
  m.utime = kNow - 10'000;
  m.sender_id = 100;
  m.source = adpilot::neighbours_t::SOURCE_ROADSIDE;
  m.count = 2;
  m.vehicles[0] = {kNow - 20'000, 2, 0, 12.5, 1.2};
  m.vehicles[1] = {kNow - 20'000, 3, 1, -4.0, 1.0};
  m.vehicles[5].position_m = kNaN;  // beyond count: ignored
  return m;
}

adpilot::operator_command_t good_command() {
  adpilot::operator_command_t m{};
  m.utime = kNow - 1'000;
  m.seq = 7;
  m.target_vehicle_id = 1;
  m.command = adpilot::operator_command_t::COMMAND_LANE_CHANGE_LEFT;
  return m;
}

adpilot::depth_t good_depth() {
  adpilot::depth_t m{};
  m.utime = kNow - 30'000;
  m.frame = 99;
  m.centre_m = 2.5f;
  m.left_m = 4.0f;
  m.right_m = 10.0f;
  m.max_range_m = 10.0f;
  return m;
}

adpilot::leader_t good_leader() {
  adpilot::leader_t m{};
  m.utime = kNow - 5'000;
  m.vehicle_id = 2;
  m.lane = 1;
  m.x_m = 3.0;
  m.y_m = 0.6;
  m.yaw_rad = 0.1;
  m.position_m = 30.0;
  m.speed_mps = 1.4;
  m.accel_mps2 = -0.3;
  return m;
}

}  // namespace

TEST_CASE("well-formed inbound messages pass validation", "[telemetry][inbound]") {
  const InboundLimits l;
  CHECK(validate(good_neighbours(), l, kNow) == Reject::kNone);
  CHECK(validate(good_command(), l, kNow) == Reject::kNone);
  CHECK(validate(good_depth(), l, kNow) == Reject::kNone);
  CHECK(validate(good_leader(), l, kNow) == Reject::kNone);
}

TEST_CASE("freshness by utime: stale and future messages are refused", "[telemetry][inbound]") {
  using adpilot::telemetry::check_age;
  CHECK(check_age(kNow - 200'000, kNow, 200'000, 100'000) == Reject::kNone);
  CHECK(check_age(kNow - 200'001, kNow, 200'000, 100'000) == Reject::kStale);
  CHECK(check_age(kNow + 100'000, kNow, 200'000, 100'000) == Reject::kNone);
  CHECK(check_age(kNow + 100'001, kNow, 200'000, 100'000) == Reject::kFuture);
  // No overflow at the extremes.
  CHECK(check_age(std::numeric_limits<std::int64_t>::min(), kNow, 1, 1) == Reject::kStale);
  CHECK(check_age(std::numeric_limits<std::int64_t>::max(), kNow, 1, 1) == Reject::kFuture);

  const InboundLimits l;
  auto c = good_command();
  c.utime = kNow - l.max_age_us_command - 1;
  CHECK(validate(c, l, kNow) == Reject::kStale);
  auto n = good_neighbours();
  n.vehicles[1].utime = kNow - 300'000;  // one entry's own measurement is old
  CHECK(validate(n, l, kNow) == Reject::kStale);
  auto d = good_depth();
  d.utime = kNow + 500'000;
  CHECK(validate(d, l, kNow) == Reject::kFuture);
}

TEST_CASE("neighbour reports with bad numbers, ids or counts are refused", "[telemetry][inbound]") {
  const InboundLimits l;
  auto m = good_neighbours();
  SECTION("non-finite position") {
    m.vehicles[1].position_m = kNaN;
    CHECK(validate(m, l, kNow) == Reject::kNotFinite);
  }
  SECTION("infinite speed") {
    m.vehicles[0].speed_mps = std::numeric_limits<double>::infinity();
    CHECK(validate(m, l, kNow) == Reject::kNotFinite);
  }
  SECTION("speed out of range") {
    m.vehicles[0].speed_mps = 41.0;
    CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
  }
  SECTION("lane out of range") {
    m.vehicles[0].lane = 3;
    CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
  }
  SECTION("count out of range") {
    m.count = 9;
    CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
    m.count = -1;
    CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
  }
  SECTION("unknown vehicle") {
    m.vehicles[1].vehicle_id = 42;
    CHECK(validate(m, l, kNow) == Reject::kUnknownId);
  }
  SECTION("unknown roadside unit") {
    m.sender_id = 101;
    CHECK(validate(m, l, kNow) == Reject::kUnknownId);
  }
  SECTION("a V2V sender must be a known vehicle") {
    m.source = adpilot::neighbours_t::SOURCE_V2V;
    CHECK(validate(m, l, kNow) == Reject::kUnknownId);
    m.sender_id = 3;
    CHECK(validate(m, l, kNow) == Reject::kNone);
  }
  SECTION("unknown source") {
    m.source = 7;
    CHECK(validate(m, l, kNow) == Reject::kUnknownCode);
  }
}

TEST_CASE("commands for another car or with unknown codes are refused", "[telemetry][inbound]") {
  const InboundLimits l;
  auto m = good_command();
  SECTION("another target") {
    m.target_vehicle_id = 2;
    CHECK(validate(m, l, kNow) == Reject::kUnknownId);
  }
  SECTION("unknown command") {
    m.command = 0;
    CHECK(validate(m, l, kNow) == Reject::kUnknownCode);
    m.command = adpilot::operator_command_t::COMMAND_HEARTBEAT + 1;
    CHECK(validate(m, l, kNow) == Reject::kUnknownCode);
  }
  SECTION("a heartbeat is a known code") {
    m.command = adpilot::operator_command_t::COMMAND_HEARTBEAT;
    CHECK(validate(m, l, kNow) == Reject::kNone);
  }
  SECTION("set-mode needs a known mode") {
    m.command = adpilot::operator_command_t::COMMAND_SET_MODE;
    m.mode = adpilot::operator_command_t::MODE_LEARN;
    CHECK(validate(m, l, kNow) == Reject::kNone);
    m.mode = 4;
    CHECK(validate(m, l, kNow) == Reject::kUnknownCode);
  }
}

TEST_CASE("depth and leader messages out of range are refused", "[telemetry][inbound]") {
  const InboundLimits l;
  auto d = good_depth();
  d.left_m = -0.1f;
  CHECK(validate(d, l, kNow) == Reject::kOutOfRange);
  d = good_depth();
  d.right_m = 10.5f;  // beyond the sensor's own range
  CHECK(validate(d, l, kNow) == Reject::kOutOfRange);
  d = good_depth();
  d.max_range_m = std::nanf("");
  CHECK(validate(d, l, kNow) == Reject::kNotFinite);

  auto m = good_leader();
  m.accel_mps2 = 25.0;
  CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
  m = good_leader();
  m.vehicle_id = 1;  // ourselves: not in the known list
  CHECK(validate(m, l, kNow) == Reject::kUnknownId);
  m = good_leader();
  m.yaw_rad = kNaN;
  CHECK(validate(m, l, kNow) == Reject::kNotFinite);
  m = good_leader();
  m.yaw_rate_radps = 12.0;  // |ω| <= 10 rad/s
  CHECK(validate(m, l, kNow) == Reject::kOutOfRange);
  m = good_leader();
  m.curvature_1pm = kNaN;
  CHECK(validate(m, l, kNow) == Reject::kNotFinite);
  m = good_leader();
  m.curvature_1pm = -0.5;  // a right-hand curve of 2 m radius is fine
  CHECK(validate(m, l, kNow) == Reject::kNone);
}

TEST_CASE("inbound messages reach the loop over memq only when valid and rejects are counted",
          "[telemetry][inbound][memq]") {
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  adpilot::test::Fence fence(lcm);
  adpilot::telemetry::Telemetry telemetry(TelemetryConfig{}, lcm);
  REQUIRE(telemetry.start());
  Inbound& in = telemetry.inbound();

  const std::int64_t now = adpilot::test::wall_utime_us();
  auto cmd = good_command();
  cmd.utime = now;
  auto bad_target = cmd;
  bad_target.target_vehicle_id = 9;
  auto stale = cmd;
  stale.utime = now - 10'000'000;
  lcm.publish("ADPILOT_COMMAND", &bad_target);
  lcm.publish("ADPILOT_COMMAND", &stale);
  lcm.publish("ADPILOT_COMMAND", &cmd);
  auto depth = good_depth();
  depth.utime = now;
  lcm.publish("ADPILOT_COMMAND", &depth);  // right channel, wrong type
  lcm.publish("ADPILOT_DEPTH", &depth);
  auto leader = good_leader();
  leader.utime = now;
  leader.speed_mps = kNaN;
  lcm.publish("ADPILOT_LEADER", &leader);

  REQUIRE(fence.pass(10s));  // the telemetry thread has dispatched everything above
  // The command for another car never takes a place in the command queue.
  CHECK(in.stats(Input::kCommand).received == 2);

  adpilot::operator_command_t cmds[8];
  adpilot::depth_t depths[8];
  adpilot::leader_t leaders[8];
  const std::int64_t drain_now = adpilot::test::wall_utime_us();
  std::size_t n_cmd = 0;
  std::size_t n_depth = 0;
  std::size_t n_leader = 0;
  {
    adpilot::alloc::AllocationCounter guard;
    n_cmd = in.drain(drain_now, cmds, 8);
    n_depth = in.drain(drain_now, depths, 8);
    n_leader = in.drain(drain_now, leaders, 8);
    CHECK(guard.count() == 0);
  }
  REQUIRE(n_cmd == 1);
  CHECK(cmds[0].seq == 7);
  CHECK(n_depth == 1);
  CHECK(n_leader == 0);

  const auto c = in.stats(Input::kCommand);
  CHECK(c.accepted == 1);
  CHECK(c.rejected[static_cast<std::size_t>(Reject::kUnknownId)] == 1);
  CHECK(c.rejected[static_cast<std::size_t>(Reject::kStale)] == 1);
  CHECK(c.rejected[static_cast<std::size_t>(Reject::kUndecodable)] == 1);
  CHECK(in.stats(Input::kLeader).rejected[static_cast<std::size_t>(Reject::kNotFinite)] == 1);
  CHECK(in.rejected_total() == 4);
}

TEST_CASE("a drain takes at most the batch asked for oldest first and a full ring drops new ones",
          "[telemetry][inbound][memq]") {
  lcm::LCM lcm("memq://");
  adpilot::test::Fence fence(lcm);
  adpilot::telemetry::Telemetry telemetry(TelemetryConfig{}, lcm);
  REQUIRE(telemetry.start());
  Inbound& in = telemetry.inbound();
  const std::int64_t now = adpilot::test::wall_utime_us();
  constexpr int kSent = static_cast<int>(Inbound::kRingCapacity) + 8;
  for (int i = 0; i < kSent; ++i) {
    auto d = good_depth();
    d.utime = now;
    d.frame = i;
    lcm.publish("ADPILOT_DEPTH", &d);
  }
  REQUIRE(fence.pass(10s));
  const auto s = in.stats(Input::kDepth);
  CHECK(s.received == Inbound::kRingCapacity);
  CHECK(s.rejected[static_cast<std::size_t>(Reject::kQueueFull)] == 8);

  adpilot::depth_t out[5];
  REQUIRE(in.drain(now, out, 5) == 5);
  CHECK(out[0].frame == 0);
  CHECK(out[4].frame == 4);
  adpilot::depth_t rest[64];
  CHECK(in.drain(now, rest, 64) == Inbound::kRingCapacity - 5);
  CHECK(in.drain(now, rest, 64) == 0);
}
