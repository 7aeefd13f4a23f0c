// The simulator's effects through sim::SimBridge: the frames the daemon would read carry the gyro
// bias, the Gauss–Markov position error and the dropouts; the floor roughness moves the car;
// each effect draws from its own stream, so the others' values stay bit for bit what they are
// with the effect off.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <vector>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/drivers/marvelmind.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/sim/bridge.hpp"
#include "support/default_car.hpp"

using adpilot::runtime::DaemonConfig;
using adpilot::sim::SimBridge;
namespace mm = adpilot::drivers::marvelmind;

namespace {

DaemonConfig effects_bridge_config() {
  DaemonConfig c;
  c.vehicle = adpilot::test::default_car();
  c.control.sample_time_s = 0.083;
  c.sim = adpilot::runtime::SimConfig{};
  c.sim->physics_step_s = 0.083 / 8;
  c.sim->duration_s = 1000.0;
  return c;
}

struct EffectsCollect : mm::Sink {
  std::vector<mm::PositionSample> positions;
  std::vector<mm::ImuRawSample> imu;
  void on_position(const mm::PositionSample& s) override { positions.push_back(s); }
  void on_imu_raw(const mm::ImuRawSample& s) override { imu.push_back(s); }
};

// One tick of t_s; what the pty holds is read and dropped (as the daemon would read it), so
// that the bridge never waits for a full tty queue.
void tick_discarding(SimBridge& b) {
  b.clock().sleep_until_ns(b.clock().now_ns() + 83'000'000);
  std::uint8_t buf[512];
  while (b.serial().read(buf, sizeof buf, 0).status == adpilot::hal::ReadStatus::kData) {
  }
}

struct Run {
  EffectsCollect frames;
  double y_m = 0.0;            // the car's true Y (at rest: constant)
  std::uint64_t dropouts = 0;  // fixes measured and lost
};

// `ticks` sleeps of t_s with the car at rest (no pulses), every frame parsed.
Run run_at_rest(const DaemonConfig& cfg, int ticks) {
  SimBridge b(cfg);
  mm::Parser parser;
  Run run;
  std::uint8_t buf[512];
  for (int k = 0; k < ticks; ++k) {
    b.clock().sleep_until_ns(b.clock().now_ns() + 83'000'000);
    for (;;) {
      const auto r = b.serial().read(buf, sizeof buf, 0);
      if (r.status != adpilot::hal::ReadStatus::kData) {
        break;
      }
      parser.feed(buf, r.bytes, b.clock().now_ns() / 1000, run.frames);
    }
  }
  run.y_m = b.vehicle_state().y_m;
  run.dropouts = b.counters().position_dropouts;
  return run;
}

}  // namespace

TEST_CASE("gyro bias: the mean yaw rate of the IMU frames converges to the bias",
          "[sim][effects][bridge]") {
  DaemonConfig cfg = effects_bridge_config();
  cfg.sim->gyro_noise_radps = 0.02;
  const EffectsCollect plain = run_at_rest(cfg, 723).frames;  // 60 s: 6000 samples at 100 Hz
  cfg.sim->effects.gyro_bias_radps = 0.005;
  const EffectsCollect biased = run_at_rest(cfg, 723).frames;
  REQUIRE(biased.imu.size() == plain.imu.size());
  REQUIRE(biased.imu.size() > 5900);
  const double lsb = 0.0175 * adpilot::math::kPi / 180.0;
  double sum = 0.0;
  for (std::size_t i = 0; i < biased.imu.size(); ++i) {
    const double g = biased.imu[i].gyro_radps[2];
    sum += g;
    // Same noise draws: each sample is the bias-free one shifted by the bias, to one LSB.
    CHECK(std::abs(g - plain.imu[i].gyro_radps[2] - 0.005) <= lsb + 1e-12);
  }
  const double n = static_cast<double>(biased.imu.size());
  // The car is at rest: mean = bias; the noise (65 LSB) dithers the quantiser, so the standard
  // error is σ/√n.
  INFO("mean " << sum / n << " rad/s, bias 0.005");
  CHECK(std::abs(sum / n - 0.005) < 5.0 * 0.02 / std::sqrt(n));
  CHECK(plain.positions.size() == biased.positions.size());
}

TEST_CASE("Gauss-Markov position error through the pty: lag-1 autocorrelation and sigma",
          "[sim][effects][bridge]") {
  DaemonConfig cfg = effects_bridge_config();
  cfg.sim->position_noise_m = 0.02;
  cfg.sim->gyro_noise_radps = 0.01;
  const EffectsCollect white = run_at_rest(cfg, 100).frames;
  cfg.sim->effects.position_noise_correlation_s = 0.2;
  const Run run = run_at_rest(cfg, 2400);  // 199.2 s: 3187 fixes at 16 Hz
  const EffectsCollect& fixes = run.frames;
  const double y0 = run.y_m;
  std::vector<double> e;
  for (const auto& p : fixes.positions) {
    e.push_back(p.y_m - y0);
  }
  const double n = static_cast<double>(e.size());
  REQUIRE(n > 3000);
  double s0 = 0.0, s1 = 0.0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    s0 += e[i] * e[i];
    if (i + 1 < e.size()) {
      s1 += e[i] * e[i + 1];
    }
  }
  const double phi = std::exp(-(1.0 / 16.0) / 0.2);  // 0.7316
  const double r1 = s1 / s0, sd = std::sqrt(s0 / n);
  INFO("lag-1 autocorrelation " << r1 << " (expected " << phi << "), sigma " << sd);
  // Standard errors (AR(1), Bartlett): √((1 − φ²)/n) ≈ 0.012 for r1; 0.5·√(2(1 + φ²)/((1 − φ²)n))
  // ≈ 2.4 % for σ. 5 of each.
  CHECK(std::abs(r1 - phi) < 5.0 * std::sqrt((1 - phi * phi) / n));
  CHECK(std::abs(sd / 0.02 - 1.0) <
        5.0 * 0.5 * std::sqrt(2 * (1 + phi * phi) / ((1 - phi * phi) * n)));
  // The IMU stream is untouched by the position error's correlation.
  for (std::size_t i = 0; i < white.imu.size(); ++i) {
    CHECK(white.imu[i].gyro_radps[2] == fixes.imu[i].gyro_radps[2]);
  }
}

TEST_CASE("dropouts: lost fixes are counted and the kept ones are unchanged",
          "[sim][effects][bridge]") {
  DaemonConfig cfg = effects_bridge_config();
  cfg.sim->position_noise_m = 0.01;
  cfg.sim->gyro_noise_radps = 0.01;
  const EffectsCollect all = run_at_rest(cfg, 1200).frames;
  cfg.sim->effects.position_dropout_probability = 0.2;
  const Run run = run_at_rest(cfg, 1200);
  const EffectsCollect& kept = run.frames;
  const std::uint64_t lost = run.dropouts;
  REQUIRE(kept.positions.size() + lost == all.positions.size());
  const double n = static_cast<double>(all.positions.size()), p = 0.2;
  INFO(lost << " of " << n << " fixes lost");
  CHECK(std::abs(static_cast<double>(lost) - n * p) < 5.0 * std::sqrt(n * p * (1 - p)));
  // Every kept fix is the fix of the full run with the same device time, bit for bit: the
  // dropout draws come from their own stream.
  std::size_t j = 0;
  for (const auto& f : kept.positions) {
    while (j < all.positions.size() && all.positions[j].device_time_us != f.device_time_us) {
      ++j;
    }
    REQUIRE(j < all.positions.size());
    CHECK(all.positions[j].x_m == f.x_m);
    CHECK(all.positions[j].y_m == f.y_m);
  }
  REQUIRE(kept.imu.size() == all.imu.size());
  for (std::size_t i = 0; i < all.imu.size(); ++i) {
    CHECK(all.imu[i].gyro_radps[2] == kept.imu[i].gyro_radps[2]);
  }
}

TEST_CASE("floor roughness moves the driven car: the yaw rate's stationary variance",
          "[sim][effects][bridge]") {
  // The default car is symmetric (l_f = l_r, C_f = C_r), so the yaw rate obeys ẋ4 = a44·x4 + ψ̈_d
  // alone (eqs. (1)–(2)): per physics step x4 ← e^{a44 dt}·x4 + (e^{a44 dt} − 1)/a44·ψ̈_d with
  // Var ψ̈_d = σ_r²/(dt·t_s) (effects.hpp), stationary variance g²·Var ψ̈_d/(1 − e^{2 a44 dt}).
  DaemonConfig cfg = effects_bridge_config();
  const double sigma_r = 0.01, speed = 0.3, dt = 0.083 / 8;
  for (double roughness : {0.0, sigma_r}) {
    cfg.sim->effects.floor_roughness_radps = roughness;
    SimBridge b(cfg);
    adpilot::drivers::Pca9685 chip(b.i2c(), cfg.pwm.chip);
    for (int i = 0; i < 100 && !chip.ready(); ++i) {
      chip.step(b.clock().now_ns() / 1000);
      b.clock().sleep_until_ns(b.clock().now_ns() + 1'000'000);
    }
    REQUIRE(chip.ready());
    const auto& esc = cfg.pwm.actuation.esc;
    REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel, esc.neutral_pulse_us).ok());
    tick_discarding(b);  // arms the ESC
    REQUIRE(chip.set_pulse_us(cfg.devices.throttle_channel,
                              adpilot::actuation::throttle_pulse_us(esc, speed))
                .ok());
    for (int k = 0; k < 60; ++k) {  // 5 s: the speed settles (lag 0.2 s)
      tick_discarding(b);
    }
    const double v = b.true_speed_mps();
    REQUIRE(std::abs(v - speed) < 0.01);
    double sum = 0.0, sum2 = 0.0;
    const int n = 1500;  // 124.5 s, one sample per tick (≈ 1.8 yaw time constants apart)
    for (int k = 0; k < n; ++k) {
      tick_discarding(b);
      const double w = b.vehicle_state().yaw_rate_radps;
      sum += w;
      sum2 += w * w;
    }
    const double var = sum2 / n - (sum / n) * (sum / n);
    if (roughness == 0.0) {
      CHECK(var == 0.0);  // no steering pulse, no disturbance: straight
      continue;
    }
    auto car = adpilot::test::default_car();
    car.speed_mps = v;
    const double a44 = adpilot::model::continuous_lateral_model(car).a(3, 3);
    const double e = std::exp(a44 * dt), g = (e - 1.0) / a44;
    const double expected = g * g * sigma_r * sigma_r / (dt * 0.083) / (1.0 - e * e);
    // Samples one tick apart are correlated by e^{a44 t_s} ≈ 0.17: about n·(1 − ρ²)/(1 + ρ²)
    // ≈ 0.94 n independent ones; the variance's relative se √(2/n_eff) ≈ 3.8 %, 5 of it 19 %.
    INFO("yaw-rate variance " << var << ", stationary " << expected);
    CHECK(std::abs(var / expected - 1.0) < 0.2);
  }
}

TEST_CASE("the realistic scenario builds a bridge with every effect on", "[sim][effects][bridge]") {
  DaemonConfig cfg =
      adpilot::runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
  adpilot::runtime::load_scenario(
      std::string(ADPILOT_SOURCE_DIR) + "/config/scenarios/learn_realistic.yaml", cfg);
  REQUIRE(cfg.sim->effects.plant_effects());
  REQUIRE(cfg.sim->effects.sensor_effects());
  SimBridge b(cfg);
  CHECK(b.vehicle().effects().tyre == adpilot::sim::TyreModel::kFiala);
  CHECK(b.vehicle().effects().servo_time_constant_s == 0.05);
  for (int k = 0; k < 240; ++k) {  // 20 s at rest: about 16 of 320 fixes lost
    tick_discarding(b);
  }
  CHECK(b.counters().serial_delivery_timeouts == 0);
  const auto& n = b.counters();
  CHECK(n.position_dropouts > 0);
  CHECK(n.position_frames + n.position_dropouts >= 318);
  CHECK(b.vehicle_state().yaw_rate_radps == 0.0);  // at rest the disturbances do not move it
}
