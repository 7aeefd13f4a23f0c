// sim::SimBridge end to end without the daemon: the real PCA9685 driver on the bridge's mock
// chip, sleeps on the bridge's clock, the pty read through bridge.serial() into the daemon's
// Marvelmind parser, and scripted neighbours on an LCM memq:// bus.
#include <lcm/lcm.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <lcm/lcm-cpp.hpp>
#include <vector>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/alloc/counter.hpp"
#include "adpilot/drivers/marvelmind.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/sim/bridge.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "support/default_car.hpp"

using adpilot::math::kPi;

using adpilot::runtime::DaemonConfig;
using adpilot::sim::SimBridge;
namespace mm = adpilot::drivers::marvelmind;
namespace act = adpilot::actuation;
using adpilot::drivers::Pca9685;

namespace {

DaemonConfig make_config(double ts = 0.083, int substeps = 8) {
  DaemonConfig c;
  c.vehicle = adpilot::test::default_car();
  c.control.sample_time_s = ts;
  c.sim = adpilot::runtime::SimConfig{};
  c.sim->physics_step_s = ts / substeps;
  c.sim->duration_s = 30.0;
  return c;
}

struct BridgeCollect : mm::Sink {
  std::vector<mm::PositionSample> positions;
  std::vector<mm::ImuRawSample> imu;
  void on_position(const mm::PositionSample& s) override { positions.push_back(s); }
  void on_imu_raw(const mm::ImuRawSample& s) override { imu.push_back(s); }
};

// The daemon's side of a tick: everything readable now (timeout 0) into the parser.
std::size_t drain(SimBridge& b, mm::Parser& parser, mm::Sink& sink) {
  std::uint8_t buf[512];
  std::size_t total = 0;
  for (;;) {
    const auto r = b.serial().read(buf, sizeof buf, 0);
    if (r.status != adpilot::hal::ReadStatus::kData) {
      return total;
    }
    total += r.bytes;
    parser.feed(buf, r.bytes, b.clock().now_ns() / 1000, sink);
  }
}

void sleep_for(SimBridge& b, std::int64_t ns) {
  b.clock().sleep_until_ns(b.clock().now_ns() + ns);
}

// Brings the real driver up on the bridge's mock chip, stepping it with the bridge's clock.
void bring_up(SimBridge& b, Pca9685& chip) {
  for (int i = 0; i < 100 && !chip.ready(); ++i) {
    chip.step(b.clock().now_ns() / 1000);
    sleep_for(b, 1'000'000);
  }
  REQUIRE(chip.ready());
  CHECK(b.pca().violations().restart_too_early == 0);
}

double servo_deg(const SimBridge& b) {
  return 90.0 + b.steering_rad() * 180.0 / kPi;
}

}  // namespace

TEST_CASE("steering and throttle: calibration maps round trip, PCA counts within one count",
          "[sim][bridge]") {
  const DaemonConfig cfg = make_config();
  SimBridge b(cfg);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  const auto& st = cfg.pwm.actuation.steering;
  const auto& esc = cfg.pwm.actuation.esc;
  const int steer = cfg.devices.steering_channel, throttle = cfg.devices.throttle_channel;
  const double count_us =
      adpilot::drivers::pca9685::count_duration_us(chip.prescale(), cfg.pwm.chip.oscillator_hz);
  const double deg_per_us = 30.0 / std::min(std::abs(st.pulse_at_120_deg_us - st.centre_pulse_us),
                                            std::abs(st.pulse_at_60_deg_us - st.centre_pulse_us));
  for (double deg : {62.0, 75.0, 90.0, 104.3, 118.0}) {
    const double pulse = act::steering_pulse_us(st, deg);
    CHECK(act::steering_servo_deg_from_pulse(st, pulse) == Approx(deg).margin(1e-9));
    REQUIRE(chip.set_pulse_us(steer, pulse).ok());
    REQUIRE(chip.set_pulse_us(throttle, esc.neutral_pulse_us).ok());
    sleep_for(b, 83'000'000);
    CHECK(std::abs(servo_deg(b) - deg) <= count_us * deg_per_us);
    // + = left: servo above 90 is a positive (left) steering angle.
    CHECK((b.steering_rad() > 0.0) == (deg > 90.5));
  }
  CHECK(b.esc_armed());  // neutral pulses armed the ESC

  const double mps_per_us =
      esc.forward_max_speed_mps / (esc.forward_max_pulse_us - esc.forward_start_pulse_us);
  for (double v : {0.1, 0.5, 1.0}) {
    const double pulse = act::throttle_pulse_us(esc, v);
    CHECK(act::speed_mps_from_throttle_pulse(esc, pulse) == Approx(v).margin(1e-12));
    REQUIRE(chip.set_pulse_us(throttle, pulse).ok());
    sleep_for(b, 83'000'000);
    CHECK(std::abs(b.commanded_speed_mps() - v) <= count_us * mps_per_us);
  }
  // Reverse straight after forward is the Traxxas brake: no reverse until neutral was seen.
  const double reverse = act::throttle_pulse_us(esc, -0.3);
  CHECK(act::speed_mps_from_throttle_pulse(esc, reverse) == Approx(-0.3).margin(1e-12));
  REQUIRE(chip.set_pulse_us(throttle, reverse).ok());
  sleep_for(b, 83'000'000);
  CHECK(b.commanded_speed_mps() == 0.0);
  REQUIRE(chip.set_pulse_us(throttle, esc.neutral_pulse_us).ok());
  sleep_for(b, 83'000'000);
  REQUIRE(chip.set_pulse_us(throttle, reverse).ok());
  sleep_for(b, 83'000'000);
  const double mps_per_us_rev =
      esc.reverse_max_speed_mps / (esc.reverse_start_pulse_us - esc.reverse_max_pulse_us);
  CHECK(std::abs(b.commanded_speed_mps() + 0.3) <= count_us * mps_per_us_rev);
}

TEST_CASE("an unarmed ESC does not drive, no pulse means stop", "[sim][bridge]") {
  const DaemonConfig cfg = make_config();
  SimBridge b(cfg);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, 1650.0).ok());
  sleep_for(b, 500'000'000);
  CHECK_FALSE(b.esc_armed());
  CHECK(b.true_speed_mps() == 0.0);
  REQUIRE(chip.set_off(cfg.devices.throttle_channel).ok());
  sleep_for(b, 83'000'000);
  CHECK(b.commanded_speed_mps() == 0.0);
}

TEST_CASE("start pose, epoch, true lateral state and the run length", "[sim][bridge]") {
  DaemonConfig cfg = make_config();
  cfg.lane.start_lane = 1;
  cfg.lane.road_start_x_m = 2.0;
  cfg.sim->initial_x1_m = 0.05;
  cfg.sim->initial_heading_rad = -0.1;
  cfg.sim->duration_s = 0.5;
  adpilot::sim::SimBridgeOptions o;
  o.epoch_us = 1'700'000'000'000'000;
  SimBridge b(cfg, nullptr, {}, o);
  CHECK(b.vehicle_state().x_m == 2.0);
  CHECK(b.vehicle_state().y_m == Approx(0.3 + 0.05));
  CHECK(b.vehicle_state().heading_rad == -0.1);
  CHECK(b.true_speed_mps() == 0.0);
  CHECK(b.ego_position_m() == Approx(0.25));  // front bumper: hedgehog at the body centre
  Eigen::Vector4d x;
  REQUIRE(b.true_lateral_state(0.3, &x));
  CHECK(x(0) == Approx(0.05));
  CHECK(x(2) == -0.1);
  CHECK(b.epoch_us(b.clock().now_ns()) == o.epoch_us);
  CHECK(b.epoch_us(b.clock().now_ns() + 2'000'000'000) == o.epoch_us + 2'000'000);
  int ticks = 0;
  while (!b.finished().load()) {  // a tick begins after each sleep
    sleep_for(b, 83'000'000);
    ++ticks;
  }
  CHECK(ticks == 7);  // 0.083·6 = 0.498 < 0.5 <= 0.581: the 7th sleep ends the run
}

TEST_CASE("fixes and IMU through the pty match the simulated car, one fix per tick",
          "[sim][bridge]") {
  // t_s = the position period (16 Hz) and the IMU at 80 Hz: every tick ends on a fix and an IMU
  // sample, so the latest of each must equal the car's state at the tick.
  DaemonConfig cfg = make_config(0.0625, 5);
  cfg.sim->position_rate_hz = 16.0;
  cfg.sim->imu_rate_hz = 80.0;
  SimBridge b(cfg);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  mm::Parser parser;
  BridgeCollect sink;
  const auto& esc = cfg.pwm.actuation.esc;
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, esc.neutral_pulse_us).ok());
  REQUIRE(chip.set_pulse_us(cfg.devices.steering_channel,
                            act::steering_pulse_us(cfg.pwm.actuation.steering, 100.0))
              .ok());
  // Align to the sensor grid, like a loop starting there.
  const std::int64_t period = 62'500'000;
  const std::int64_t t0 =
      SimBridge::kStartNs + ((b.clock().now_ns() - SimBridge::kStartNs) / period + 1) * period;
  b.clock().sleep_until_ns(t0);
  drain(b, parser, sink);
  sink = BridgeCollect{};
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, act::throttle_pulse_us(esc, 0.5)).ok());
  const double mm_tol = 0.0005 + 1e-9;
  const double lsb = 0.0175 * kPi / 180.0;
  for (int k = 1; k <= 40; ++k) {
    b.clock().sleep_until_ns(t0 + k * period);
    const std::size_t positions_before = sink.positions.size(), imu_before = sink.imu.size();
    const std::size_t bytes = drain(b, parser, sink);
    REQUIRE(sink.positions.size() - positions_before == 1);
    REQUIRE(sink.imu.size() - imu_before == 5);
    CHECK(bytes == 29 + 5 * 39);
    const auto& fix = sink.positions.back();
    const auto& s = b.vehicle_state();
    CHECK(std::abs(fix.x_m - s.x_m) <= mm_tol);
    CHECK(std::abs(fix.y_m - s.y_m) <= mm_tol);
    CHECK(fix.valid);
    CHECK(fix.address == b.hedgehog_address());
    // The 0x0011 timestamp has ms resolution (62.5 ms periods round half up).
    const std::int64_t t_us = (b.clock().now_ns() - SimBridge::kStartNs) / 1000;
    CHECK(fix.device_time_us == (t_us + 500) / 1000 * 1000);
    CHECK(std::abs(sink.imu.back().gyro_radps[2] - s.yaw_rate_radps) <= 0.5 * lsb + 1e-12);
  }
  CHECK(b.true_speed_mps() > 0.4);
  CHECK(b.vehicle_state().y_m > 0.0);  // steered left (servo 100°)
  CHECK(parser.counters().crc_errors == 0);
  CHECK(parser.counters().bytes_skipped == 0);
  CHECK(b.counters().serial_delivery_timeouts == 0);
  // The car's speed follows the lag from the tick the command changed (t0).
  const double v_cmd = b.commanded_speed_mps();
  CHECK(b.true_speed_mps() == Approx(v_cmd * (1.0 - std::exp(-40 * 0.0625 / 0.2))).epsilon(1e-9));
}

TEST_CASE("frames per tick at the default rates, and the cost of a simulated tick",
          "[sim][bridge][bench]") {
  const DaemonConfig cfg = make_config();  // t_s 83 ms, 8 substeps, 16 Hz fixes, 100 Hz IMU
  SimBridge b(cfg);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  mm::Parser parser;
  BridgeCollect sink;
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, 1500.0).ok());
  sleep_for(b, 83'000'000);
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, 1630.0).ok());
  REQUIRE(chip.set_pulse_us(cfg.devices.steering_channel, 1560.0).ok());
  drain(b, parser, sink);
  const std::int64_t start = b.clock().now_ns();
  const std::size_t p0 = sink.positions.size(), i0 = sink.imu.size();
  const int ticks = 600;
  std::uint64_t bytes = 0;
  double wall_s = 0.0;
  for (int k = 1; k <= ticks; ++k) {
    const auto w0 = std::chrono::steady_clock::now();
    b.clock().sleep_until_ns(start + k * 83'000'000LL);
    wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    bytes += drain(b, parser, sink);
  }
  // Grid arithmetic: events at kStartNs + n·P in (start, end].
  auto events = [&](std::int64_t period_ns) {
    const std::int64_t a = start - SimBridge::kStartNs, e = a + ticks * 83'000'000LL;
    return static_cast<std::size_t>(e / period_ns - a / period_ns);
  };
  CHECK(sink.positions.size() - p0 == events(62'500'000));
  CHECK(sink.imu.size() - i0 == events(10'000'000));
  CHECK(bytes == 29 * events(62'500'000) + 39 * events(10'000'000));
  CHECK(b.counters().serial_delivery_timeouts == 0);
  std::cout << "sim bench: " << ticks << " ticks of 83 ms: " << 1e6 * wall_s / ticks
            << " us wall per tick (physics, frames, pty write + delivery wait); "
            << static_cast<double>(sink.positions.size() - p0) / ticks << " fixes, "
            << static_cast<double>(sink.imu.size() - i0) / ticks << " IMU frames, "
            << static_cast<double>(bytes) / ticks << " bytes per tick; "
            << b.counters().physics_steps << " physics segments, "
            << b.vehicle().model_computations() << " model computations\n";
}

TEST_CASE("noise is seeded: same seed same bytes, statistics as configured", "[sim][bridge]") {
  DaemonConfig cfg = make_config();
  cfg.sim->position_noise_m = 0.01;
  cfg.sim->gyro_noise_radps = 0.02;
  cfg.sim->seed = 42;
  auto run = [&](std::vector<mm::PositionSample>* fixes) {
    SimBridge b(cfg);
    mm::Parser parser;
    BridgeCollect sink;
    for (int k = 0; k < 150; ++k) {  // car at rest (no pulses): truth is the start pose
      sleep_for(b, 83'000'000);
      drain(b, parser, sink);
    }
    *fixes = sink.positions;
    return b.vehicle_state();
  };
  std::vector<mm::PositionSample> a, c;
  const auto truth = run(&a);
  run(&c);
  REQUIRE(a.size() == c.size());
  REQUIRE(a.size() > 150);
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].x_m == c[i].x_m);
    CHECK(a[i].y_m == c[i].y_m);
    const double e = a[i].y_m - truth.y_m;
    sum += e;
    sum2 += e * e;
  }
  const double n = static_cast<double>(a.size());
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  CHECK(std::abs(mean) < 4.0 * 0.01 / std::sqrt(n));
  CHECK(sd == Approx(0.01).epsilon(0.2));
}

TEST_CASE("position latency: a fix is written latency later with its time-passed field",
          "[sim][bridge]") {
  DaemonConfig cfg = make_config();
  cfg.sim->position_latency_s = 0.1;
  SimBridge b(cfg);
  mm::Parser parser;
  BridgeCollect sink;
  for (int k = 0; k < 24; ++k) {
    sleep_for(b, 83'000'000);
    drain(b, parser, sink);
  }
  // Fixes measured at n·62.5 ms and written 100 ms later: those written by 1.992 s.
  const std::int64_t now = b.clock().now_ns() - SimBridge::kStartNs;
  CHECK(sink.positions.size() == static_cast<std::size_t>((now - 100'000'000) / 62'500'000 + 1));
  for (const auto& p : sink.positions) {
    CHECK(p.latency_ms == 100);
  }
  const std::int64_t last = (now - 100'000'000) / 62'500'000;  // index of the last fix
  CHECK(sink.positions.back().device_time_us == (last * 62'500 + 500) / 1000 * 1000);
}

namespace {

struct NeighbourLog {
  std::vector<adpilot::neighbours_t> messages;
  static void on(const lcm_recv_buf_t* rbuf, const char*, void* self) {
    adpilot::neighbours_t m{};
    if (m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) >= 0) {
      static_cast<NeighbourLog*>(self)->messages.push_back(m);
    }
  }
};

// ∫ of a piecewise-linear profile written out for the two profiles below.
double distance_a(double t) {  // (0, 0.3) → (2, 0.5): v = 0.3 + 0.1 t, then 0.5
  return t <= 2.0 ? 0.3 * t + 0.05 * t * t : 0.8 + 0.5 * (t - 2.0);
}
double distance_b(double tau) {  // (0, 0.2) → (1, 0.6): v = 0.2 + 0.4 τ, then 0.6
  return tau <= 1.0 ? 0.2 * tau + 0.2 * tau * tau : 0.4 + 0.6 * (tau - 1.0);
}

}  // namespace

TEST_CASE("scripted neighbours on memq: profile positions, the lateral trigger, delivery",
          "[sim][bridge][lcm]") {
  DaemonConfig cfg = make_config();
  adpilot::runtime::ScriptedNeighbour a, bn;
  a.vehicle_id = 2;
  a.lane = 1;
  a.start_position_m = 1.0;
  a.speed_profile = {{0.0, 0.3}, {2.0, 0.5}};
  bn.vehicle_id = 3;
  bn.lane = 1;
  bn.start_position_m = -1.0;
  bn.speed_profile = {{0.0, 0.2}, {1.0, 0.6}};
  bn.trigger_lateral_offset_m = 0.05;
  cfg.sim->neighbours = {a, bn};
  cfg.sim->neighbour_rate_hz = 10.0;

  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  NeighbourLog log;
  const std::string channel =
      cfg.telemetry.inputs[adpilot::telemetry::index(adpilot::telemetry::Input::kNeighbours)];
  lcm_subscribe(lcm.getUnderlyingLCM(), channel.c_str(), &NeighbourLog::on, &log);
  // The daemon's inbound side, played by the test: dispatch what is queued, report the count.
  auto delivered = [&]() -> std::uint64_t {
    while (lcm.handleTimeout(0) > 0) {
    }
    return log.messages.size();
  };
  adpilot::sim::SimBridgeOptions o;
  o.epoch_us = 1'700'000'000'000'000;
  SimBridge b(cfg, &lcm, delivered, o);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  const auto& esc = cfg.pwm.actuation.esc;
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, esc.neutral_pulse_us).ok());
  sleep_for(b, 83'000'000);
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, act::throttle_pulse_us(esc, 0.5)).ok());
  REQUIRE(chip.set_pulse_us(cfg.devices.steering_channel,
                            act::steering_pulse_us(cfg.pwm.actuation.steering, 105.0))
              .ok());
  std::int64_t last_below_ns = 0, first_above_ns = -1;
  for (int k = 0; k < 60; ++k) {
    sleep_for(b, 83'000'000);
    const double off = std::abs(b.vehicle_state().y_m - 0.0);
    if (off < 0.05) {
      last_below_ns = b.clock().now_ns() - SimBridge::kStartNs;
    } else if (first_above_ns < 0) {
      first_above_ns = b.clock().now_ns() - SimBridge::kStartNs;
    }
  }
  CHECK(b.counters().neighbour_delivery_timeouts == 0);
  REQUIRE(first_above_ns > 0);
  const std::int64_t trig = b.counters().trigger_time_ns;
  CHECK(trig > last_below_ns);
  CHECK(trig <= first_above_ns);
  // One roadside message per 100 ms from t = 0.
  const std::int64_t now = b.clock().now_ns() - SimBridge::kStartNs;
  REQUIRE(log.messages.size() == static_cast<std::size_t>(now / 100'000'000 + 1));
  CHECK(b.counters().neighbour_messages == log.messages.size());
  for (std::size_t k = 0; k < log.messages.size(); ++k) {
    const auto& m = log.messages[k];
    const double t = 0.1 * static_cast<double>(k);
    CHECK(m.utime == o.epoch_us + static_cast<std::int64_t>(k) * 100'000);
    CHECK(m.source == adpilot::neighbours_t::SOURCE_ROADSIDE);
    CHECK(m.sender_id == 100);
    REQUIRE(m.count == 2);
    CHECK(m.vehicles[0].vehicle_id == 2);
    CHECK(m.vehicles[0].lane == 1);
    CHECK(m.vehicles[0].utime == m.utime);
    CHECK(m.vehicles[0].position_m == Approx(1.0 + distance_a(t)).margin(1e-9));
    CHECK(m.vehicles[0].speed_mps == Approx(t <= 2.0 ? 0.3 + 0.1 * t : 0.5).margin(1e-9));
    const double ts_trig = static_cast<double>(trig) * 1e-9;
    const auto& v = m.vehicles[1];
    CHECK(v.vehicle_id == 3);
    if (static_cast<std::int64_t>(k) * 100'000'000 < trig) {
      CHECK(v.position_m == Approx(-1.0 + 0.2 * t).margin(1e-9));  // first knot's speed holds
      CHECK(v.speed_mps == Approx(0.2).margin(1e-12));
    } else {
      const double tau = t - ts_trig;
      CHECK(v.position_m == Approx(-1.0 + 0.2 * ts_trig + distance_b(tau)).margin(1e-9));
      CHECK(v.speed_mps == Approx(tau <= 1.0 ? 0.2 + 0.4 * tau : 0.6).margin(1e-9));
    }
  }
  // The accessors agree with the last message's time when it is now.
  CHECK(b.neighbours().size() == 2);
}

// Reproduces a nondeterminism: the bridge waited only for its neighbour messages, so with a
// depth camera and no neighbours a reading could still be in the daemon's LCM queue when the
// next tick began, and the tick that saw the obstacle depended on the machine's load.
TEST_CASE("every depth reading is delivered before the simulated sleep returns",
          "[sim][bridge][lcm]") {
  DaemonConfig cfg = make_config();
  adpilot::runtime::SimObstacle wall;
  wall.lane = 0;
  wall.position_m = 6.0;
  cfg.sim->obstacles = {wall};
  REQUIRE(cfg.sim->neighbours.empty());
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  std::uint64_t handled = 0;
  const std::string channel =
      cfg.telemetry.inputs[adpilot::telemetry::index(adpilot::telemetry::Input::kDepth)];
  lcm_subscribe(
      lcm.getUnderlyingLCM(), channel.c_str(),
      [](const lcm_recv_buf_t*, const char*, void* self) { ++*static_cast<std::uint64_t*>(self); },
      &handled);
  // The daemon's inbound side, played by the test: it handles what is queued only when asked.
  auto delivered = [&]() -> std::uint64_t {
    while (lcm.handleTimeout(0) > 0) {
    }
    return handled;
  };
  SimBridge b(cfg, &lcm, delivered);
  for (int k = 0; k < 24; ++k) {
    sleep_for(b, 83'000'000);
    REQUIRE(handled == b.counters().depth_messages);
  }
  REQUIRE(b.counters().depth_messages >= 24 * 83 * cfg.sim->depth_rate_hz / 1000 - 1);
  REQUIRE(b.counters().neighbour_delivery_timeouts == 0);
}

TEST_CASE("configuration errors are refused before anything runs", "[sim][bridge]") {
  DaemonConfig cfg = make_config();
  cfg.sim.reset();
  CHECK_THROWS_AS(SimBridge(cfg), std::invalid_argument);
  cfg = make_config();
  adpilot::runtime::ScriptedNeighbour n;
  n.vehicle_id = 55;  // not a known id: the daemon's inbound check would drop every message
  cfg.sim->neighbours = {n};
  CHECK_THROWS_WITH(SimBridge(cfg), Catch::Contains("known_vehicle_ids"));
  cfg = make_config();
  cfg.sim->physics_step_s = 0.1;
  CHECK_THROWS_AS(SimBridge(cfg), std::invalid_argument);
}

TEST_CASE("V2V neighbours: one message per car and period, sent by that car",
          "[sim][bridge][lcm]") {
  DaemonConfig cfg = make_config();
  adpilot::runtime::ScriptedNeighbour a, c;
  a.vehicle_id = 2;
  a.speed_profile = {{0.0, 0.4}};
  c.vehicle_id = 4;
  c.lane = 0;
  c.start_position_m = 3.0;
  cfg.sim->neighbours = {a, c};
  lcm::LCM lcm("memq://");
  REQUIRE(lcm.good());
  NeighbourLog log;
  lcm_subscribe(lcm.getUnderlyingLCM(), "ADPILOT_NEIGHBOURS", &NeighbourLog::on, &log);
  auto delivered = [&]() -> std::uint64_t {
    while (lcm.handleTimeout(0) > 0) {
    }
    return log.messages.size();
  };
  adpilot::sim::SimBridgeOptions o;
  o.neighbour_sender = adpilot::sim::NeighbourSender::kV2V;
  SimBridge b(cfg, &lcm, delivered, o);
  for (int k = 0; k < 6; ++k) {
    sleep_for(b, 83'000'000);
  }
  // 0.498 s: periods at 0, 0.1, ..., 0.4 → 5 periods × 2 cars.
  REQUIRE(log.messages.size() == 10);
  for (std::size_t i = 0; i < log.messages.size(); ++i) {
    const auto& m = log.messages[i];
    CHECK(m.source == adpilot::neighbours_t::SOURCE_V2V);
    CHECK(m.count == 1);
    CHECK(m.sender_id == m.vehicles[0].vehicle_id);
    const double t = 0.1 * static_cast<double>(i / 2);
    if (m.sender_id == 2) {
      CHECK(m.vehicles[0].position_m == Approx(0.4 * t).margin(1e-12));
    } else {
      CHECK(m.sender_id == 4);
      CHECK(m.vehicles[0].position_m == 3.0);  // empty profile: parked
      CHECK(m.vehicles[0].speed_mps == 0.0);
    }
  }
  CHECK(b.neighbours()[0].position_m == Approx(0.4 * 0.498).margin(1e-12));
}

TEST_CASE("real-time pacing changes only the wall-clock speed, not the run", "[sim][bridge]") {
  DaemonConfig cfg = make_config();
  cfg.sim->position_noise_m = 0.005;
  auto run = [&](double factor) {
    adpilot::sim::SimBridgeOptions o;
    o.realtime_factor = factor;
    SimBridge b(cfg, nullptr, {}, o);
    mm::Parser parser;
    BridgeCollect sink;
    for (int k = 0; k < 12; ++k) {
      sleep_for(b, 83'000'000);
      drain(b, parser, sink);
    }
    return sink.positions;
  };
  const auto fast = run(0.0), paced = run(20.0);  // 1 s of simulation in ~50 ms
  REQUIRE(fast.size() == paced.size());
  for (std::size_t i = 0; i < fast.size(); ++i) {
    CHECK(fast[i].x_m == paced[i].x_m);
    CHECK(fast[i].y_m == paced[i].y_m);
    CHECK(fast[i].device_time_us == paced[i].device_time_us);
  }
}

TEST_CASE("a simulated sleep does not allocate (without LCM neighbours)", "[sim][bridge]") {
  const DaemonConfig cfg = make_config();
  SimBridge b(cfg);
  Pca9685 chip(b.i2c(), cfg.pwm.chip);
  bring_up(b, chip);
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, 1500.0).ok());
  sleep_for(b, 83'000'000);
  REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, 1640.0).ok());
  REQUIRE(chip.set_pulse_us(cfg.devices.steering_channel, 1540.0).ok());
  std::size_t allocations = 0;
  {
    adpilot::alloc::AllocationCounter guard;
    for (int k = 0; k < 50; ++k) {  // speed still changing: a new model every segment
      sleep_for(b, 83'000'000);
      std::uint8_t buf[512];
      while (b.serial().read(buf, sizeof buf, 0).status == adpilot::hal::ReadStatus::kData) {
      }
    }
    allocations = guard.count();
  }
  CHECK(allocations == 0);
  CHECK(b.vehicle().model_computations() > 100);
}

TEST_CASE("the shipped simulator configuration and its scenarios build a bridge", "[sim][bridge]") {
  for (const char* file : {"/config/sim.yaml"}) {
    const DaemonConfig cfg =
        adpilot::runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + file);
    REQUIRE(cfg.sim.has_value());
    SimBridge b(cfg);  // ids, lanes, rates and steps accepted
    sleep_for(b, static_cast<std::int64_t>(cfg.control.sample_time_s * 1e9));
    CHECK(b.counters().position_frames >= 1);
    CHECK(b.neighbours().size() == cfg.sim->neighbours.size());
  }
}

TEST_CASE("speed_time_constant_s = 0: the speed follows the command at once", "[sim][vehicle]") {
  adpilot::sim::SimVehicle v(adpilot::test::default_car(),
                             adpilot::model::Discretisation::kZeroOrderHold, 0.0);
  v.reset(0.0, 0.0, 0.0, 0.0);
  v.step(0.0, 0.4, 0.01);
  CHECK(v.state().speed_mps == 0.4);
}
