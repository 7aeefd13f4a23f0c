// Clock steps, floods and malformed messages on the inbound side, over memq:// with this thread
// driving both delivery (handle) and the loop's ticks, and a test clock for the rate limits: no
// waits.
//   - a host clock step of +60 s / -60 s: inputs stamped after the step are still accepted, and
//     their utimes land on the loop's own (unstepped) timeline; an emergency STOP / DISENGAGE is
//     accepted whatever its utime; a stale or far-future ENGAGE is still refused;
//   - messages with trailing bytes after the encoding are refused and counted;
//   - commands are all delivered under a 20k msg/s flood of other traffic, and the flood raises
//     a counted health flag.
#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <cstdint>
#include <cstring>
#include <lcm/lcm-cpp.hpp>
#include <limits>
#include <random>
#include <vector>

#include "adpilot/telemetry/auth.hpp"
#include "adpilot/telemetry/inbound.hpp"
#include "support/temp_dir.hpp"

using adpilot::telemetry::Inbound;
using adpilot::telemetry::Input;
using adpilot::telemetry::Reject;
using adpilot::telemetry::TelemetryConfig;
using C = adpilot::operator_command_t;

namespace {

constexpr std::int64_t kEpoch0 = 1'700'000'000'000'000;  // the loop's epoch at monotonic 0

class TestClock final : public adpilot::telemetry::ReceiveClock {
 public:
  std::int64_t now_us() const noexcept override { return t_us; }
  std::int64_t t_us = 0;
};

void deliver_all(lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

adpilot::operator_command_t inbound_command(std::int8_t code, std::int64_t utime,
                                            std::int64_t seq = 1, std::int32_t target = 1) {
  adpilot::operator_command_t m{};
  m.utime = utime;
  m.seq = seq;
  m.target_vehicle_id = target;
  m.command = code;
  return m;
}

std::size_t rejected(const Inbound& in, Input channel, Reject r) {
  return in.stats(channel).rejected[static_cast<std::size_t>(r)];
}

}  // namespace

TEST_CASE("a host clock step neither locks commands out nor shifts the loop's timeline",
          "[telemetry][inbound][clock]") {
  // The host: the loop's timeline is epoch(mono) = kEpoch0 + mono (HardwareBridge::epoch_us,
  // offset taken at start); the wall clock senders stamp with is that plus the step.
  const std::int64_t step_us = GENERATE(std::int64_t{60'000'000}, std::int64_t{-60'000'000});
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  Inbound in(TelemetryConfig{});
  in.subscribe(lcm);
  adpilot::operator_command_t out[8];

  std::int64_t mono = 5'000'000;
  auto epoch = [&] { return kEpoch0 + mono; };
  auto wall = [&](std::int64_t step) { return epoch() + step; };

  // Before the step: a lane change stamped 10 ms ago is accepted.
  auto before = inbound_command(C::COMMAND_LANE_CHANGE_LEFT, wall(0) - 10'000, 1);
  lcm.publish("ADPILOT_COMMAND", &before);
  deliver_all(lcm);
  REQUIRE(in.drain(epoch(), wall(0), out, 8) == 1);
  CHECK(out[0].utime == epoch() - 10'000);

  // The step. A sender on the stepped clock stamps its command 10 ms before the next tick.
  mono += 83'333;
  auto after = inbound_command(C::COMMAND_LANE_CHANGE_RIGHT, wall(step_us) - 10'000, 2);
  SECTION("judged on the frozen start offset (the defect) it is refused") {
    lcm.publish("ADPILOT_COMMAND", &after);
    deliver_all(lcm);
    CHECK(in.drain(epoch(), out, 8) == 0);
    CHECK(rejected(in, Input::kCommand, step_us > 0 ? Reject::kFuture : Reject::kStale) == 1);
  }
  SECTION("judged on the wall clock now it is accepted, on the loop's timeline") {
    lcm.publish("ADPILOT_COMMAND", &after);
    deliver_all(lcm);
    REQUIRE(in.drain(epoch(), wall(step_us), out, 8) == 1);
    CHECK(out[0].seq == 2);
    CHECK(out[0].utime == epoch() - 10'000);  // 10 ms old on the loop's timeline too
    // A command stamped before the step and delivered after it is as old (or as early) as the
    // step says, and refused; a STOP stamped the same way is honoured.
    auto old_engage = inbound_command(C::COMMAND_ENGAGE, wall(0) - 10'000, 3);
    auto old_stop = inbound_command(C::COMMAND_STOP, wall(0) - 10'000, 4);
    lcm.publish("ADPILOT_COMMAND", &old_engage);
    lcm.publish("ADPILOT_COMMAND", &old_stop);
    deliver_all(lcm);
    REQUIRE(in.drain(epoch(), wall(step_us), out, 8) == 1);
    CHECK(out[0].command == C::COMMAND_STOP);
    CHECK(out[0].utime == 0);  // out of window: honoured, but no heartbeat
  }
  in.unsubscribe(lcm);
}

TEST_CASE("STOP and DISENGAGE are honoured whatever their utime, ENGAGE only when fresh",
          "[telemetry][inbound][clock]") {
  lcm::LCM lcm("memq://");
  Inbound in(TelemetryConfig{});
  in.subscribe(lcm);
  const std::int64_t now = kEpoch0;
  const std::int64_t absurd[] = {0,
                                 -1,
                                 std::numeric_limits<std::int64_t>::min(),
                                 std::numeric_limits<std::int64_t>::max(),
                                 now + 3'600'000'000LL,
                                 now - 3'600'000'000LL};
  std::int64_t seq = 0;
  for (const std::int64_t t : absurd) {
    for (const std::int8_t code :
         {C::COMMAND_STOP, C::COMMAND_DISENGAGE, C::COMMAND_ENGAGE, C::COMMAND_LANE_CHANGE_LEFT}) {
      auto m = inbound_command(code, t, ++seq);
      lcm.publish("ADPILOT_COMMAND", &m);
    }
  }
  auto fresh = inbound_command(C::COMMAND_ENGAGE, now - 1'000, ++seq);
  lcm.publish("ADPILOT_COMMAND", &fresh);
  deliver_all(lcm);
  adpilot::operator_command_t out[32];
  const std::size_t n = in.drain(now, out, 32);
  REQUIRE(n == 2 * std::size(absurd) + 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    CHECK((out[i].command == C::COMMAND_STOP || out[i].command == C::COMMAND_DISENGAGE));
    CHECK(out[i].utime == 0);
  }
  CHECK(out[n - 1].seq == seq);
  CHECK(out[n - 1].utime == now - 1'000);
  // Of the stale / future ENGAGEs and lane changes: utimes 0, -1, min and now - 1 h are stale,
  // max and now + 1 h from the future.
  CHECK(rejected(in, Input::kCommand, Reject::kStale) == 2 * 4);
  CHECK(rejected(in, Input::kCommand, Reject::kFuture) == 2 * 2);
  in.unsubscribe(lcm);
}

TEST_CASE("inbound messages with bytes after their encoding are refused and counted",
          "[telemetry][inbound][trailing]") {
  lcm::LCM lcm("memq://");
  Inbound in(TelemetryConfig{});
  in.subscribe(lcm);
  const std::int64_t now = kEpoch0;
  auto raw = [](const auto& m, std::size_t extra) {
    std::vector<std::uint8_t> d(static_cast<std::size_t>(m.getEncodedSize()) + extra, 0xA5);
    REQUIRE(m.encode(d.data(), 0, m.getEncodedSize()) == m.getEncodedSize());
    return d;
  };
  auto publish = [&](const char* channel, const std::vector<std::uint8_t>& d) {
    lcm.publish(channel, d.data(), static_cast<unsigned>(d.size()));
  };
  const auto cmd = inbound_command(C::COMMAND_LANE_CHANGE_LEFT, now - 1'000);
  adpilot::depth_t depth{};
  depth.utime = now - 1'000;
  depth.centre_m = depth.left_m = depth.right_m = depth.max_range_m = 5.0f;
  publish("ADPILOT_COMMAND", raw(cmd, 1));
  publish("ADPILOT_COMMAND", raw(cmd, 64));
  publish("ADPILOT_COMMAND", raw(cmd, 0));
  publish("ADPILOT_DEPTH", raw(depth, 3));
  publish("ADPILOT_DEPTH", raw(depth, 0));
  // Inside an envelope (auth off: unwrapped, not verified): payload_size beyond the encoding.
  std::vector<std::uint8_t> inner = raw(cmd, 2);
  adpilot::telemetry::FleetKey k{};
  k[0] = 1;
  publish("ADPILOT_COMMAND", adpilot::telemetry::sign_envelope(k, "ADPILOT_COMMAND", 7, 1,
                                                               inner.data(), inner.size()));
  // The envelope itself with a byte after it.
  inner.resize(inner.size() - 2);
  auto env =
      adpilot::telemetry::sign_envelope(k, "ADPILOT_COMMAND", 7, 2, inner.data(), inner.size());
  publish("ADPILOT_COMMAND", env);
  env.push_back(0);
  publish("ADPILOT_COMMAND", env);
  deliver_all(lcm);

  adpilot::operator_command_t out[8];
  CHECK(in.drain(now, out, 8) == 2);  // the exact plain one and the exact envelope
  adpilot::depth_t depths[8];
  CHECK(in.drain(now, depths, 8) == 1);
  CHECK(rejected(in, Input::kCommand, Reject::kTrailing) == 4);
  CHECK(rejected(in, Input::kDepth, Reject::kTrailing) == 1);
  CHECK(in.rejected_total(Reject::kTrailing) == 5);
  in.unsubscribe(lcm);
}

TEST_CASE("50 of 50 commands get through a 20k msg/s flood, which raises a counted flag",
          "[telemetry][inbound][flood]") {
  // 50 ticks at 12 Hz (4.17 s); each tick one lane-change request for this car among 1667 flood
  // messages (20k msg/s), at a seeded random place. Delivery is in chunks of 16 messages, as the
  // telemetry thread dispatches (handle_batch), so LCM's own queues never overflow.
  enum class Flood { kOtherCar, kGarbage, kOtherChannels, kUnsignedEngage };
  const Flood flood =
      GENERATE(Flood::kOtherCar, Flood::kGarbage, Flood::kOtherChannels, Flood::kUnsignedEngage);
  CAPTURE(static_cast<int>(flood));
  adpilot::test::TempDir dir;
  TelemetryConfig config;
  adpilot::telemetry::FleetKey key{};
  for (std::size_t i = 0; i < key.size(); ++i) {
    key[i] = static_cast<std::uint8_t>(0x40 + i);
  }
  const bool signed_commands = flood == Flood::kUnsignedEngage;
  if (signed_commands) {
    const std::string path = dir.path() + "/fleet.key";
    {
      std::FILE* f = std::fopen(path.c_str(), "wb");
      REQUIRE(f != nullptr);
      std::fwrite(key.data(), 1, key.size(), f);
      std::fclose(f);
    }
    REQUIRE(::chmod(path.c_str(), 0600) == 0);
    config.auth.enabled = true;
    config.auth.key_file = path;
    config.auth.sender_ids = {7};
  }
  TestClock clock;
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  Inbound in(config, &clock);
  in.subscribe(lcm);

  constexpr int kTicks = 50;
  constexpr std::int64_t kTickUs = 83'333;
  constexpr int kFloodPerTick = 1667;  // 20'004 msg/s
  constexpr std::int64_t kStepUs = kTickUs / (kFloodPerTick + 1);
  std::mt19937 rng(20261221);
  std::uniform_int_distribution<int> where(0, kFloodPerTick);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> length(1, 300);
  std::vector<std::uint8_t> garbage;
  adpilot::neighbours_t nb{};
  nb.sender_id = 100;
  nb.source = adpilot::neighbours_t::SOURCE_ROADSIDE;
  adpilot::depth_t depth{};
  depth.centre_m = depth.left_m = depth.right_m = depth.max_range_m = 5.0f;

  int delivered = 0;
  int in_chunk = 0;
  std::int64_t flood_sent = 0;
  std::size_t sent_on[adpilot::telemetry::kInputCount] = {};
  adpilot::operator_command_t out[8];
  for (int tick = 0; tick < kTicks; ++tick) {
    const std::int64_t tick_start = tick * kTickUs;
    const int ours_at = where(rng);
    for (int i = 0; i <= kFloodPerTick; ++i) {
      clock.t_us = tick_start + i * kStepUs;
      const std::int64_t utime = kEpoch0 + clock.t_us;
      if (i == ours_at) {
        const auto m = inbound_command(
            tick % 2 == 0 ? C::COMMAND_LANE_CHANGE_LEFT : C::COMMAND_LANE_CHANGE_RIGHT, utime,
            1000 + tick);
        if (signed_commands) {
          const auto d = adpilot::telemetry::sign_message(key, "ADPILOT_COMMAND", 7, tick + 1, m);
          lcm.publish("ADPILOT_COMMAND", d.data(), static_cast<unsigned>(d.size()));
        } else {
          lcm.publish("ADPILOT_COMMAND", &m);
        }
      } else {
        ++flood_sent;
        switch (flood) {
          case Flood::kOtherCar: {
            const auto m = inbound_command(C::COMMAND_LANE_CHANGE_LEFT, utime, i, 2);
            lcm.publish("ADPILOT_COMMAND", &m);
            break;
          }
          case Flood::kGarbage:
            garbage.resize(static_cast<std::size_t>(length(rng)));
            for (auto& b : garbage) {
              b = static_cast<std::uint8_t>(byte(rng));
            }
            lcm.publish("ADPILOT_COMMAND", garbage.data(), static_cast<unsigned>(garbage.size()));
            break;
          case Flood::kOtherChannels:
            if (i % 2 == 0) {
              nb.utime = utime;
              lcm.publish("ADPILOT_NEIGHBOURS", &nb);
              ++sent_on[adpilot::telemetry::index(Input::kNeighbours)];
            } else {
              depth.utime = utime;
              lcm.publish("ADPILOT_DEPTH", &depth);
              ++sent_on[adpilot::telemetry::index(Input::kDepth)];
            }
            break;
          case Flood::kUnsignedEngage: {
            const auto m = inbound_command(C::COMMAND_ENGAGE, utime, i);
            lcm.publish("ADPILOT_COMMAND", &m);
            break;
          }
        }
      }
      if (++in_chunk == 16) {
        deliver_all(lcm);
        in_chunk = 0;
      }
    }
    deliver_all(lcm);
    in_chunk = 0;
    // The loop's tick, at the end of the tick period.
    clock.t_us = tick_start + kTickUs;
    const std::size_t n = in.drain(kEpoch0 + clock.t_us, out, 8);
    for (std::size_t j = 0; j < n; ++j) {
      delivered += out[j].seq == 1000 + tick ? 1 : 0;
    }
    // Keep the other rings drained as the daemon does.
    adpilot::neighbours_t nbs[8];
    adpilot::depth_t ds[8];
    while (in.drain(kEpoch0 + clock.t_us, nbs, 8) > 0) {
    }
    while (in.drain(kEpoch0 + clock.t_us, ds, 8) > 0) {
    }
  }
  CHECK(flood_sent == std::int64_t{kTicks} * kFloodPerTick);
  CHECK(delivered == kTicks);
  CHECK(in.stats(Input::kCommand).accepted == static_cast<std::uint64_t>(kTicks));
  // The flag is up at the end of the flood and counted once per flooded channel (continuous).
  CHECK(in.flooding());
  const double seconds = static_cast<double>(kTicks * kTickUs) / 1e6;
  switch (flood) {
    case Flood::kOtherCar:
      CHECK(rejected(in, Input::kCommand, Reject::kUnknownId) ==
            static_cast<std::size_t>(flood_sent));
      CHECK(in.flood_total() == 1);
      break;
    case Flood::kGarbage:
      CHECK(rejected(in, Input::kCommand, Reject::kUndecodable) +
                rejected(in, Input::kCommand, Reject::kTrailing) ==
            static_cast<std::size_t>(flood_sent));
      CHECK(in.flood_total() == 1);
      break;
    case Flood::kUnsignedEngage:
      CHECK(rejected(in, Input::kCommand, Reject::kUnauthenticated) ==
            static_cast<std::size_t>(flood_sent));
      CHECK(in.flood_total() == 1);
      break;
    case Flood::kOtherChannels: {
      CHECK(in.flood_total() == 2);
      // Each channel takes at most its burst plus rate × duration; the rest is dropped unread.
      for (const Input ch : {Input::kNeighbours, Input::kDepth}) {
        const double rate = config.limits.max_rate_hz[adpilot::telemetry::index(ch)];
        const double allowed = std::max(16.0, rate / 4.0) + rate * seconds;
        const std::size_t sent = sent_on[adpilot::telemetry::index(ch)];
        const std::size_t limited = rejected(in, ch, Reject::kRateLimited);
        CAPTURE(rate, allowed, sent, limited);
        CHECK(static_cast<double>(sent - limited) <= allowed + 1.0);
        CHECK(static_cast<double>(sent - limited) >= allowed - rate * 0.002 - 2.0);
      }
      break;
    }
  }
  // A second of quiet clears the flag.
  clock.t_us += Inbound::kFloodHoldUs + 1;
  CHECK_FALSE(in.flooding());
  in.unsubscribe(lcm);
}
