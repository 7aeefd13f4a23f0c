// The simulated car's effects (effects.hpp): the Fiala tyre force, static tyre loads, and the
// seeded processes of the sensors and disturbances.
#include "adpilot/sim/effects.hpp"

#include <cmath>

namespace adpilot::sim {

double fiala_lateral_force(double tan_slip, double cornering_n_per_rad, double mu,
                           double normal_load_n) noexcept {
  const double limit = mu * normal_load_n;  // μ·F_z: the force of a fully sliding patch
  if (!(limit > 0.0)) {
    return 0.0;
  }
  const double lambda = std::abs(tan_slip) * cornering_n_per_rad / (3.0 * limit);  // θ·|tan α|
  if (lambda >= 1.0) {
    return std::copysign(limit, tan_slip);
  }
  return cornering_n_per_rad * tan_slip * (1.0 - lambda + lambda * lambda / 3.0);
}

double front_tyre_load_n(double mass_kg, double cg_to_front_m, double cg_to_rear_m) noexcept {
  return 0.5 * mass_kg * kGravityMps2 * cg_to_rear_m / (cg_to_front_m + cg_to_rear_m);
}

double rear_tyre_load_n(double mass_kg, double cg_to_front_m, double cg_to_rear_m) noexcept {
  return 0.5 * mass_kg * kGravityMps2 * cg_to_front_m / (cg_to_front_m + cg_to_rear_m);
}

double GaussMarkov::step(double dt_s, math::Random& rng) noexcept {
  const double n = rng.normal();
  if (!started_ || !(tau_ > 0.0)) {
    started_ = true;
    value_ = sigma_ * n;  // the stationary law (or white)
    return value_;
  }
  const double phi = std::exp(-dt_s / tau_);
  value_ = phi * value_ + sigma_ * std::sqrt(1.0 - phi * phi) * n;
  return value_;
}

double GyroBias::sample(double dt_s) noexcept {
  if (!started_) {
    started_ = true;
    return bias_;
  }
  if (walk_ > 0.0) {
    bias_ += walk_ * std::sqrt(dt_s) * rng_.normal();
  }
  return bias_;
}

bool FixDropout::drop(double t_s) noexcept {
  if (!enabled()) {
    return false;
  }
  const double u = rng_.uniform();  // drawn for every fix: the stream does not depend on bursts
  if (in_burst_) {
    if (t_s < burst_end_s_) {
      return true;
    }
    in_burst_ = false;
  }
  if (u < probability_) {
    in_burst_ = burst_s_ > 0.0;
    burst_end_s_ = t_s + burst_s_;
    return true;
  }
  return false;
}

DisturbanceSource::DisturbanceSource(double gust_n, double gust_time_constant_s,
                                     double roughness_radps, double control_period_s,
                                     std::uint64_t seed) noexcept
    : gust_n_(gust_n),
      roughness_radps_(roughness_radps),
      control_period_s_(control_period_s),
      gust_(gust_n, gust_time_constant_s),
      gust_rng_(seed ^ stream::kGust),
      roughness_rng_(seed ^ stream::kRoughness) {}

const LateralDisturbance& DisturbanceSource::advance(double dt_s) noexcept {
  if (gust_n_ > 0.0) {
    current_.force_n = gust_.step(dt_s, gust_rng_);
  }
  if (roughness_radps_ > 0.0 && dt_s > 0.0) {
    current_.yaw_accel_radps2 =
        roughness_radps_ / std::sqrt(dt_s * control_period_s_) * roughness_rng_.normal();
  }
  return current_;
}

}  // namespace adpilot::sim
