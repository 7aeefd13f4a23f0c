// Sum-of-sinusoids exploration: bounds, reproducibility, validation, spectrum.
#include <catch2/catch.hpp>
#include <cmath>

#include "adpilot/adp/exploration.hpp"

using adpilot::adp::ExplorationConfig;
using adpilot::adp::SumOfSinusoids;

TEST_CASE("Exploration is bounded by its amplitude and reproducible from the seed") {
  ExplorationConfig c;
  c.amplitude = 0.2;
  c.seed = 9;
  const SumOfSinusoids a(c, 0.083), b(c, 0.083);
  double peak = 0.0;
  double mean = 0.0;
  for (long k = 0; k < 5000; ++k) {
    CHECK(a.value(0, k) == b.value(0, k));
    peak = std::max(peak, std::abs(a.value(0, k)));
    mean += a.value(0, k) / 5000.0;
  }
  CHECK(peak <= 0.2 + 1e-12);
  CHECK(peak > 0.05);
  CHECK(std::abs(mean) < 0.02);
  c.seed = 10;
  const SumOfSinusoids other(c, 0.083);
  CHECK(other.value(0, 3) != a.value(0, 3));
}

TEST_CASE("Exploration power lies inside the configured band") {
  // Project η onto sin/cos at a frequency inside and outside the band [5, 6] rad/s.
  ExplorationConfig c;
  c.amplitude = 1.0;
  c.omega_min_rad_s = 5.0;
  c.omega_max_rad_s = 6.0;
  c.count = 4;
  const double ts = 0.01;
  const SumOfSinusoids eta(c, ts);
  auto power = [&](double omega) {
    double s = 0, co = 0;
    const int n = 20000;  // 200 s: frequency resolution 2π/200 ≈ 0.03 rad/s
    for (int k = 0; k < n; ++k) {
      s += eta.value(0, k) * std::sin(omega * k * ts);
      co += eta.value(0, k) * std::cos(omega * k * ts);
    }
    return (s * s + co * co) / (double(n) * n);
  };
  double in_band = 0;
  for (double w = 5.0; w <= 6.0; w += 0.01) {
    in_band = std::max(in_band, power(w));
  }
  CHECK(in_band > 100 * power(2.0));
  CHECK(in_band > 100 * power(12.0));
}

TEST_CASE("Exploration refuses frequencies at or above Nyquist and bad counts") {
  ExplorationConfig c;
  c.omega_max_rad_s = 40.0;  // π/0.083 ≈ 37.85 rad/s
  CHECK_THROWS_AS(SumOfSinusoids(c, 0.083), std::invalid_argument);
  CHECK(validate(c, 0.083).find("omega_max_rad_s") != std::string::npos);
  c = ExplorationConfig{};
  c.count = 0;
  CHECK_THROWS_AS(SumOfSinusoids(c, 0.083), std::invalid_argument);
  c = ExplorationConfig{};
  c.amplitude = -1;
  CHECK_FALSE(validate(c, 0.083).empty());
}
