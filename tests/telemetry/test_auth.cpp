// Authentication of inbound messages: the HMAC-SHA256 wrapper against the
// RFC 4231 known answers, the fleet key file's checks, the envelope's verification (wrong key,
// altered bytes, truncated MAC, unknown signer, replayed and backwards counters), and the
// policy through the real LCM path over memq:// (unsigned ENGAGE refused and counted, unsigned
// STOP accepted unless configured otherwise).
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <lcm/lcm-cpp.hpp>
#include <string>
#include <vector>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/telemetry/auth.hpp"
#include "adpilot/telemetry/inbound.hpp"
#include "support/temp_dir.hpp"

using adpilot::telemetry::Authenticator;
using adpilot::telemetry::AuthVerdict;
using adpilot::telemetry::FleetKey;
using adpilot::telemetry::hmac_sha256;
using adpilot::telemetry::Inbound;
using adpilot::telemetry::Input;
using adpilot::telemetry::Mac;
using adpilot::telemetry::Reject;
using adpilot::telemetry::TelemetryConfig;

namespace {

std::string hex(const Mac& mac) {
  std::string s;
  char b[3];
  for (const std::uint8_t v : mac) {
    std::snprintf(b, sizeof b, "%02x", v);
    s += b;
  }
  return s;
}

const std::uint8_t* bytes(const char* s) {
  return reinterpret_cast<const std::uint8_t*>(s);
}

// A key made by the test (never a committed secret): bytes 1..32.
FleetKey test_key(std::uint8_t salt = 0) {
  FleetKey k{};
  for (std::size_t i = 0; i < k.size(); ++i) {
    k[i] = static_cast<std::uint8_t>(i + 1 + salt);
  }
  return k;
}

std::string key_hex(const FleetKey& k) {
  std::string s;
  char b[3];
  for (const std::uint8_t v : k) {
    std::snprintf(b, sizeof b, "%02x", v);
    s += b;
  }
  return s;
}

std::string write_file(const std::string& path, const std::string& content, mode_t mode) {
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << content;
  }
  REQUIRE(::chmod(path.c_str(), mode) == 0);
  return path;
}

adpilot::auth_t decode_envelope(const std::vector<std::uint8_t>& data) {
  adpilot::auth_t e{};
  REQUIRE(e.decode(data.data(), 0, static_cast<int>(data.size())) == static_cast<int>(data.size()));
  return e;
}

adpilot::operator_command_t command(std::int8_t code, std::int64_t utime) {
  adpilot::operator_command_t m{};
  m.utime = utime;
  m.seq = 1;
  m.target_vehicle_id = 1;
  m.command = code;
  return m;
}

std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Dispatches everything queued on a memq instance on this thread (no telemetry thread: the
// test drives delivery itself, no waits).
void handle_all(lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

}  // namespace

TEST_CASE("HMAC-SHA256 through the wrapper matches RFC 4231 test cases 1 and 2",
          "[telemetry][auth]") {
  // RFC 4231 §4.2: Key = 0x0b × 20, Data = "Hi There".
  const std::vector<std::uint8_t> key1(20, 0x0b);
  CHECK(hex(hmac_sha256(key1.data(), key1.size(), bytes("Hi There"), 8)) ==
        "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  // RFC 4231 §4.3: Key = "Jefe", Data = "what do ya want for nothing?".
  const char* data2 = "what do ya want for nothing?";
  const std::string mac2 = "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843";
  CHECK(hex(hmac_sha256(bytes("Jefe"), 4, bytes(data2), std::strlen(data2))) == mac2);
  // The same data in two parts (how the envelope is MACed: channel, then the encoding).
  CHECK(hex(hmac_sha256(bytes("Jefe"), 4, bytes(data2), 10, bytes(data2) + 10,
                        std::strlen(data2) - 10)) == mac2);
  // A wrong key gives another MAC.
  CHECK(hex(hmac_sha256(bytes("Jeff"), 4, bytes(data2), std::strlen(data2))) != mac2);
}

TEST_CASE("the fleet key file must be private, regular and exactly one key", "[telemetry][auth]") {
  adpilot::test::TempDir dir;
  const FleetKey k = test_key();
  using adpilot::telemetry::load_key_file;
  SECTION("hex with a newline, mode 0600") {
    CHECK(load_key_file(write_file(dir.path() + "/k", key_hex(k) + "\n", 0600)) == k);
  }
  SECTION("32 raw bytes, mode 0400") {
    CHECK(load_key_file(write_file(dir.path() + "/k",
                                   std::string(reinterpret_cast<const char*>(k.data()), k.size()),
                                   0400)) == k);
  }
  SECTION("mode 0644 is refused with the mode and the fix in the message") {
    const std::string p = write_file(dir.path() + "/k", key_hex(k), 0644);
    CHECK_THROWS_WITH(load_key_file(p), Catch::Contains("mode 0644") &&
                                            Catch::Contains("group or others") &&
                                            Catch::Contains("chmod 600"));
  }
  SECTION("group-readable 0640 and world-writable 0602 are refused") {
    CHECK_THROWS_WITH(load_key_file(write_file(dir.path() + "/k", key_hex(k), 0640)),
                      Catch::Contains("mode 0640"));
    CHECK_THROWS_WITH(load_key_file(write_file(dir.path() + "/k", key_hex(k), 0602)),
                      Catch::Contains("mode 0602"));
  }
  SECTION("missing") {
    CHECK_THROWS_WITH(load_key_file(dir.path() + "/none"), Catch::Contains("cannot open"));
  }
  SECTION("a symbolic link is not followed") {
    const std::string target = write_file(dir.path() + "/k", key_hex(k), 0600);
    REQUIRE(::symlink(target.c_str(), (dir.path() + "/link").c_str()) == 0);
    CHECK_THROWS_WITH(load_key_file(dir.path() + "/link"), Catch::Contains("cannot open"));
  }
  SECTION("wrong length, not hex, all zeros") {
    CHECK_THROWS_WITH(load_key_file(write_file(dir.path() + "/k", key_hex(k).substr(2), 0600)),
                      Catch::Contains("62 bytes"));
    std::string bad = key_hex(k);
    bad[5] = 'g';
    CHECK_THROWS_WITH(load_key_file(write_file(dir.path() + "/k", bad, 0600)),
                      Catch::Contains("not hexadecimal"));
    CHECK_THROWS_WITH(load_key_file(write_file(dir.path() + "/k", std::string(64, '0'), 0600)),
                      Catch::Contains("all zeros"));
  }
}

TEST_CASE("an envelope verifies only with the key, channel, signer and a new counter",
          "[telemetry][auth]") {
  const FleetKey k = test_key();
  Authenticator a(k, {7, 8});
  const auto cmd = command(adpilot::operator_command_t::COMMAND_ENGAGE, 1);
  auto sign = [&](const FleetKey& key, std::int32_t sender, std::int64_t counter,
                  const std::string& channel = "ADPILOT_COMMAND") {
    return adpilot::telemetry::sign_message(key, channel, sender, counter, cmd);
  };
  auto verify = [&](const std::vector<std::uint8_t>& data,
                    const char* channel = "ADPILOT_COMMAND") {
    return a.verify(channel, data.data(), data.size(), decode_envelope(data));
  };

  const auto good = sign(k, 7, 100);
  CHECK(verify(good) == AuthVerdict::kOk);
  SECTION("replayed: the same counter again") {
    CHECK(verify(good) == AuthVerdict::kReplay);
  }
  SECTION("counter going backwards") {
    CHECK(verify(sign(k, 7, 99)) == AuthVerdict::kReplay);
    CHECK(verify(sign(k, 7, 101)) == AuthVerdict::kOk);  // forwards again
  }
  SECTION("counters are per sender") {
    CHECK(verify(sign(k, 8, 5)) == AuthVerdict::kOk);
  }
  SECTION("wrong key") {
    CHECK(verify(sign(test_key(1), 7, 101)) == AuthVerdict::kBadMac);
  }
  SECTION("signed for another channel") {
    CHECK(verify(sign(k, 7, 101, "ADPILOT_LEADER")) == AuthVerdict::kBadMac);
  }
  SECTION("one altered payload bit") {
    auto d = sign(k, 7, 101);
    d[30] ^= 0x01;
    CHECK(verify(d) == AuthVerdict::kBadMac);
  }
  SECTION("truncated MAC: its last 16 bytes zero") {
    auto d = sign(k, 7, 101);
    std::memset(d.data() + d.size() - 16, 0, 16);
    CHECK(verify(d) == AuthVerdict::kBadMac);
  }
  SECTION("unknown signer") {
    CHECK(verify(sign(k, 9, 101)) == AuthVerdict::kUnknownSender);
  }
  SECTION("a forged message cannot advance the counter") {
    CHECK(verify(sign(test_key(1), 7, 1'000'000)) == AuthVerdict::kBadMac);
    CHECK(verify(sign(k, 7, 101)) == AuthVerdict::kOk);
  }
  SECTION("verification does not allocate") {
    const auto d = sign(k, 7, 101);
    const adpilot::auth_t e = decode_envelope(d);
    adpilot::alloc::AllocationCounter guard;
    CHECK(a.verify("ADPILOT_COMMAND", d.data(), d.size(), e) == AuthVerdict::kOk);
    CHECK(guard.count() == 0);
  }
}

TEST_CASE("with auth enabled a key file readable by others refuses the start",
          "[telemetry][auth]") {
  adpilot::test::TempDir dir;
  TelemetryConfig c;
  c.auth.enabled = true;
  c.auth.sender_ids = {7};
  c.auth.key_file = write_file(dir.path() + "/fleet.key", key_hex(test_key()), 0644);
  CHECK_THROWS_AS(Inbound(c), std::runtime_error);
  CHECK_THROWS_WITH(Inbound(c), Catch::Contains("mode 0644"));
  c.auth.key_file = dir.path() + "/missing.key";
  CHECK_THROWS_WITH(Inbound(c), Catch::Contains("cannot open"));
  c.auth.key_file = write_file(dir.path() + "/fleet.key", key_hex(test_key()), 0600);
  CHECK_NOTHROW(Inbound(c));
}

TEST_CASE(
    "unsigned ENGAGE, lane changes and heartbeats are refused and counted, STOP passes unless "
    "barred",
    "[telemetry][auth][memq]") {
  adpilot::test::TempDir dir;
  const FleetKey k = test_key();
  TelemetryConfig c;
  c.auth.enabled = true;
  c.auth.sender_ids = {7, 2};
  c.auth.require_leader = true;
  c.auth.key_file = write_file(dir.path() + "/fleet.key", key_hex(k), 0600);
  using C = adpilot::operator_command_t;
  const bool stop_unsigned = GENERATE(true, false);
  c.auth.accept_unauthenticated_stop = stop_unsigned;
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  Inbound in(c);
  in.subscribe(lcm);

  const std::int64_t now = wall_us();
  auto publish_raw = [&](const char* channel, const std::vector<std::uint8_t>& d) {
    lcm.publish(channel, d.data(), static_cast<unsigned>(d.size()));
  };
  // Unsigned: ENGAGE, two lane changes, SET_MODE, a heartbeat (a spoofed one must not keep a
  // dead link alive), STOP, DISENGAGE.
  for (const std::int8_t code :
       {C::COMMAND_ENGAGE, C::COMMAND_LANE_CHANGE_LEFT, C::COMMAND_LANE_CHANGE_RIGHT,
        C::COMMAND_SET_MODE, C::COMMAND_HEARTBEAT, C::COMMAND_STOP, C::COMMAND_DISENGAGE}) {
    const auto m = command(code, now);
    lcm.publish("ADPILOT_COMMAND", &m);
  }
  // Signed ENGAGE (counter 1), then its replay, a wrong-key copy, a truncated envelope.
  auto engage = command(C::COMMAND_ENGAGE, now);
  engage.seq = 42;
  const auto signed_engage = adpilot::telemetry::sign_message(k, "ADPILOT_COMMAND", 7, 1, engage);
  publish_raw("ADPILOT_COMMAND", signed_engage);
  publish_raw("ADPILOT_COMMAND", signed_engage);
  publish_raw("ADPILOT_COMMAND",
              adpilot::telemetry::sign_message(test_key(3), "ADPILOT_COMMAND", 7, 2, engage));
  auto truncated = adpilot::telemetry::sign_message(k, "ADPILOT_COMMAND", 7, 3, engage);
  truncated.resize(truncated.size() - 16);
  publish_raw("ADPILOT_COMMAND", truncated);
  // A signed heartbeat passes.
  publish_raw("ADPILOT_COMMAND",
              adpilot::telemetry::sign_message(k, "ADPILOT_COMMAND", 7, 4,
                                               command(C::COMMAND_HEARTBEAT, now)));
  // Leader: unsigned refused; signed by itself (2) accepted; signed by 7 for vehicle 2 refused.
  adpilot::leader_t leader{};
  leader.utime = now;
  leader.vehicle_id = 2;
  leader.lane = 1;
  lcm.publish("ADPILOT_LEADER", &leader);
  publish_raw("ADPILOT_LEADER",
              adpilot::telemetry::sign_message(k, "ADPILOT_LEADER", 2, 1, leader));
  publish_raw("ADPILOT_LEADER",
              adpilot::telemetry::sign_message(k, "ADPILOT_LEADER", 7, 9, leader));
  handle_all(lcm);

  adpilot::operator_command_t out[16];
  const std::size_t n = in.drain(now, out, 16);
  const auto s = in.stats(Input::kCommand);
  auto rejected = [&](Reject r) { return s.rejected[static_cast<std::size_t>(r)]; };
  // 5 unsigned non-safe commands, +2 unsigned safe ones when STOP/DISENGAGE must be signed.
  CHECK(rejected(Reject::kUnauthenticated) == (stop_unsigned ? 5u : 7u));
  CHECK(rejected(Reject::kReplay) == 1);
  CHECK(rejected(Reject::kBadMac) == 1);
  CHECK(rejected(Reject::kUndecodable) == 1);  // the truncated envelope
  REQUIRE(n == (stop_unsigned ? 4u : 2u));
  if (stop_unsigned) {
    CHECK(out[0].command == C::COMMAND_STOP);
    CHECK(out[1].command == C::COMMAND_DISENGAGE);
  }
  CHECK(out[n - 2].command == C::COMMAND_ENGAGE);
  CHECK(out[n - 2].seq == 42);
  CHECK(out[n - 1].command == C::COMMAND_HEARTBEAT);

  adpilot::leader_t leaders[4];
  REQUIRE(in.drain(now, leaders, 4) == 1);
  const auto ls = in.stats(Input::kLeader);
  CHECK(ls.rejected[static_cast<std::size_t>(Reject::kUnauthenticated)] == 1);
  CHECK(ls.rejected[static_cast<std::size_t>(Reject::kUnknownSigner)] == 1);
  CHECK(in.unauthenticated_total() == (stop_unsigned ? 5u : 7u) + 1 + 1 + 1 + 1);
  in.unsubscribe(lcm);
}

TEST_CASE("MAC cost per message", "[telemetry][auth][.bench]") {
  // Informational (hidden tag): verification time of one command envelope.
  const FleetKey k = test_key();
  constexpr int kN = 20000;
  std::vector<std::vector<std::uint8_t>> d;
  d.reserve(kN);
  for (int i = 0; i < kN; ++i) {
    d.push_back(adpilot::telemetry::sign_message(
        k, "ADPILOT_COMMAND", 7, i + 1, command(adpilot::operator_command_t::COMMAND_ENGAGE, i)));
  }
  Authenticator a(k, {7});
  // Thread CPU time as well as wall time: on a shared, loaded machine the wall figure includes
  // time spent waiting for a core.
  auto cpu_us = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) / 1e3;
  };
  const double c0 = cpu_us();
  const auto t0 = std::chrono::steady_clock::now();
  int ok = 0;
  for (int i = 0; i < kN; ++i) {
    adpilot::auth_t e{};
    e.decode(d[i].data(), 0, static_cast<int>(d[i].size()));
    ok += a.verify("ADPILOT_COMMAND", d[i].data(), d[i].size(), e) == AuthVerdict::kOk;
  }
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = cpu_us() - c0;
  CHECK(ok == kN);
  std::printf("auth: decode + verify %.2f us wall, %.2f us CPU per %zu-byte envelope\n", us / kN,
              cpu / kN, d[0].size());
}
