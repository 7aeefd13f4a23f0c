// The simulator's seeded sensor and disturbance processes (sim/effects.hpp) against their laws:
// the Gauss–Markov process's autocorrelation exp(−Δt/τ) and stationary σ, the gyro bias's mean
// and its random walk's variance σ_w²·t, the dropout fraction within a binomial bound and the
// bursts' length, the floor's yaw disturbance per step. Every bound is a multiple of the
// estimator's standard error, every stream seeded: the outcome is fixed, and a wrong law fails.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <vector>

#include "adpilot/math/random.hpp"
#include "adpilot/sim/effects.hpp"

using adpilot::math::Random;
using adpilot::sim::DisturbanceSource;
using adpilot::sim::FixDropout;
using adpilot::sim::GaussMarkov;
using adpilot::sim::GyroBias;

namespace {

double autocorrelation(const std::vector<double>& e, std::size_t lag) {
  const double n = static_cast<double>(e.size());
  double mean = 0.0;
  for (double v : e) {
    mean += v;
  }
  mean /= n;
  double c0 = 0.0, ck = 0.0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    c0 += (e[i] - mean) * (e[i] - mean);
    if (i + lag < e.size()) {
      ck += (e[i] - mean) * (e[i + lag] - mean);
    }
  }
  return ck / c0;
}

}  // namespace

TEST_CASE("Gauss-Markov error: autocorrelation exp(-lag/tau) and the stationary sigma",
          "[sim][effects]") {
  const double sigma = 0.02, tau = 0.2, dt = 1.0 / 16.0;  // Marvelmind at 16 Hz
  const std::size_t n = 200000;
  GaussMarkov e(sigma, tau);
  Random rng(7);
  std::vector<double> samples(n);
  for (double& s : samples) {
    s = e.step(dt, rng);
  }
  const double phi = std::exp(-dt / tau);
  for (std::size_t lag : {1, 2, 4, 8}) {
    const double expected = std::pow(phi, static_cast<double>(lag));
    // Bartlett's variance of an AR(1) sample autocorrelation at lag k:
    // [(1 + φ²)(1 − φ^{2k})/(1 − φ²) − 2k φ^{2k}]/n.
    const double p2k = std::pow(phi, 2.0 * lag);
    const double se = std::sqrt(((1 + phi * phi) * (1 - p2k) / (1 - phi * phi) - 2.0 * lag * p2k) /
                                static_cast<double>(n));
    const double r = autocorrelation(samples, lag);
    INFO("lag " << lag << ": measured " << r << ", expected " << expected << " (se " << se << ")");
    CHECK(std::abs(r - expected) < 5.0 * se);
  }
  double sum2 = 0.0;
  for (double s : samples) {
    sum2 += s * s;
  }
  const double sd = std::sqrt(sum2 / n);
  // Var of the sample variance of an AR(1): 2σ⁴(1 + φ²)/((1 − φ²) n); the sd's relative se is
  // half the variance's.
  const double rel_se = 0.5 * std::sqrt(2.0 * (1 + phi * phi) / ((1 - phi * phi) * n));
  INFO("sigma measured " << sd << ", configured " << sigma << " (relative se " << rel_se << ")");
  CHECK(std::abs(sd / sigma - 1.0) < 5.0 * rel_se);
}

TEST_CASE("Gauss-Markov with tau = 0 is the white noise of the same stream, bit for bit",
          "[sim][effects]") {
  GaussMarkov e(0.01, 0.0);
  Random a(42), b(42);
  for (int i = 0; i < 1000; ++i) {
    CHECK(e.step(0.0625, a) == 0.01 * b.normal());
  }
}

TEST_CASE("gyro bias: constant without a walk, the walk's variance grows as sigma_w^2 t",
          "[sim][effects]") {
  GyroBias fixed(0.005, 0.0, 7);
  for (int i = 0; i < 100; ++i) {
    CHECK(fixed.sample(0.01) == 0.005);
  }
  const double walk = 1e-3, dt = 0.01;
  const int runs = 4000;
  const int checkpoints[] = {100, 200, 400};
  double sum[3] = {0, 0, 0}, sum2[3] = {0, 0, 0};
  for (int r = 0; r < runs; ++r) {
    GyroBias b(0.005, walk, static_cast<std::uint64_t>(r));
    b.sample(dt);  // t = 0: b0
    int next = 0;
    for (int k = 1; k <= 400; ++k) {
      const double v = b.sample(dt) - 0.005;
      if (k == checkpoints[next]) {
        sum[next] += v;
        sum2[next] += v * v;
        ++next;
      }
    }
  }
  for (int i = 0; i < 3; ++i) {
    const double t = checkpoints[i] * dt;
    const double mean = sum[i] / runs;
    const double var = sum2[i] / runs - mean * mean;
    const double expected = walk * walk * t;
    INFO("t = " << t << " s: variance " << var << ", sigma_w^2 t = " << expected);
    CHECK(std::abs(var / expected - 1.0) < 5.0 * std::sqrt(2.0 / (runs - 1)));
    CHECK(std::abs(mean) < 5.0 * std::sqrt(expected / runs));
  }
}

TEST_CASE("dropouts: the lost fraction is within a binomial bound", "[sim][effects]") {
  const double p = 0.05;
  const int n = 100000;
  FixDropout d(p, 0.0, 7);
  int lost = 0;
  for (int i = 0; i < n; ++i) {
    lost += d.drop(i / 16.0) ? 1 : 0;
  }
  const double sd = std::sqrt(n * p * (1 - p));  // binomial(n, p)
  INFO(lost << " of " << n << " lost; expected " << n * p << " +- " << sd);
  CHECK(std::abs(lost - n * p) < 5.0 * sd);
  FixDropout off(0.0, 0.0, 7);
  for (int i = 0; i < 1000; ++i) {
    CHECK_FALSE(off.drop(i / 16.0));
  }
}

TEST_CASE("dropout bursts lose every fix of the configured length", "[sim][effects]") {
  // At 16 Hz a 0.3 s burst loses the fixes at t0, t0 + 1/16, ..., t0 + 4/16 < t0 + 0.3: five.
  const double p = 0.02, burst = 0.3, rate = 16.0;
  const int length = 5, n = 200000;
  FixDropout d(p, burst, 11);
  std::vector<int> runs;
  int run = 0, eligible = 0, starts = 0;
  for (int i = 0; i < n; ++i) {
    const bool lost = d.drop(i / rate);
    if (lost) {
      ++run;
    } else if (run > 0) {
      runs.push_back(run);
      run = 0;
    }
    if (!lost) {
      ++eligible;  // a kept fix was outside a burst and drew no dropout
    }
  }
  REQUIRE(runs.size() > 100);
  for (int r : runs) {
    CHECK(r % length == 0);  // back-to-back bursts merge into multiples of the length
  }
  for (int r : runs) {
    starts += r / length;
  }
  // Each burst start is one success of the draws made outside bursts (kept fixes + starts).
  const double trials = eligible + starts;
  const double sd = std::sqrt(trials * p * (1 - p));
  INFO(starts << " bursts in " << trials << " draws outside bursts");
  CHECK(std::abs(starts - trials * p) < 5.0 * sd);
}

TEST_CASE("floor roughness: the yaw acceleration per physics step has sigma_r / sqrt(dt t_s)",
          "[sim][effects]") {
  const double sigma_r = 0.01, ts = 0.083, dt = ts / 8;
  const int n = 100000;
  DisturbanceSource d(0.0, 0.5, sigma_r, ts, 7);
  double sum2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const auto& w = d.advance(dt);
    CHECK(w.force_n == 0.0);
    sum2 += w.yaw_accel_radps2 * w.yaw_accel_radps2;
  }
  const double expected = sigma_r / std::sqrt(dt * ts);
  const double sd = std::sqrt(sum2 / n);
  CHECK(std::abs(sd / expected - 1.0) < 5.0 * std::sqrt(0.5 / n));
  // Switching the gust on leaves the roughness stream alone (and vice versa).
  DisturbanceSource both(0.05, 0.5, sigma_r, ts, 7), rough(0.0, 0.5, sigma_r, ts, 7),
      gust(0.05, 0.5, 0.0, ts, 7);
  for (int i = 0; i < 1000; ++i) {
    const auto& w = both.advance(dt);
    CHECK(w.yaw_accel_radps2 == rough.advance(dt).yaw_accel_radps2);
    CHECK(w.force_n == gust.advance(dt).force_n);
  }
}
