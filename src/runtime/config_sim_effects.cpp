// The simulator's sensor noise levels and effects (sim_effects.hpp) from one mapping: the `sim:`
// section of the configuration or a scenario's `sim:` block (config_reader.hpp).
#include <sstream>

#include "config_reader.hpp"

namespace adpilot::runtime::config {

namespace {

// A number in a range with open or closed ends, stated as such in the error.
double real_in(const Reader& r, const YAML::Node& m, const std::string& p, const std::string& key,
               double lo, bool lo_open, double hi, bool hi_open, double fallback) {
  if (!has(m, key)) {
    return fallback;
  }
  std::ostringstream range;
  range << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
  const YAML::Node node = r.value(m, p, key);
  double v = 0.0;
  if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v)) {
    r.yaml().fail(node, join(p, key),
                  "'" + (node.IsScalar() ? node.Scalar() : std::string("?")) +
                      "' is not a finite number; allowed " + range.str());
  }
  if ((lo_open ? !(v > lo) : v < lo) || (hi_open ? !(v < hi) : v > hi)) {
    std::ostringstream s;
    s << v << " is outside the allowed range " << range.str();
    r.yaml().fail(node, join(p, key), s.str());
  }
  return v;
}

}  // namespace

// Each key not written keeps the value `sim` holds (the defaults, or the configuration file's for
// a scenario's block), or with `realistic: true` takes the realistic set's.
void read_sim_effects(const Reader& r, const YAML::Node& m, const std::string& p, SimConfig& sim) {
  namespace rs = realistic;
  const bool real = r.flag_or(m, p, "realistic", false);
  auto pick = [real](double realistic_value, double current) {
    return real ? realistic_value : current;
  };
  sim.position_noise_m = r.real_or(m, p, "position_noise_m", 0.0, 1.0,
                                   pick(rs::kPositionNoiseM, sim.position_noise_m));
  sim.gyro_noise_radps = r.real_or(m, p, "gyro_noise_radps", 0.0, 10.0,
                                   pick(rs::kGyroNoiseRadps, sim.gyro_noise_radps));
  sim.position_latency_s = r.real_or(m, p, "position_latency_s", 0.0, 1.0,
                                     pick(rs::kPositionLatencyS, sim.position_latency_s));
  SimEffects& e = sim.effects;
  e.realistic = e.realistic || real;
  e.servo_time_constant_s = r.real_or(m, p, "servo_time_constant_s", 0.0, 1.0,
                                      pick(rs::kServoTimeConstantS, e.servo_time_constant_s));
  const SimEffects::Tyre tyre = real ? rs::kTyre : e.tyre;
  e.tyre = r.choice_or(m, p, "tyre_model", {"linear", "fiala"},
                       tyre == SimEffects::Tyre::kFiala ? "fiala" : "linear") == "fiala"
               ? SimEffects::Tyre::kFiala
               : SimEffects::Tyre::kLinear;
  e.tyre_friction_mu = real_in(r, m, p, "tyre_friction_mu", 0.0, true, 2.0, false,
                               pick(rs::kTyreFrictionMu, e.tyre_friction_mu));
  e.gyro_bias_radps =
      r.real_or(m, p, "gyro_bias_radps", -1.0, 1.0, pick(rs::kGyroBiasRadps, e.gyro_bias_radps));
  e.gyro_bias_walk_radps_per_sqrt_s =
      r.real_or(m, p, "gyro_bias_walk_radps_per_sqrt_s", 0.0, 1.0,
                pick(rs::kGyroBiasWalkRadpsPerSqrtS, e.gyro_bias_walk_radps_per_sqrt_s));
  e.position_noise_correlation_s =
      r.real_or(m, p, "position_noise_correlation_s", 0.0, 10.0,
                pick(rs::kPositionNoiseCorrelationS, e.position_noise_correlation_s));
  e.position_dropout_probability =
      real_in(r, m, p, "position_dropout_probability", 0.0, false, 1.0, true,
              pick(rs::kPositionDropoutProbability, e.position_dropout_probability));
  e.position_dropout_burst_s =
      r.real_or(m, p, "position_dropout_burst_s", 0.0, 10.0,
                pick(rs::kPositionDropoutBurstS, e.position_dropout_burst_s));
  e.lateral_gust_n =
      r.real_or(m, p, "lateral_gust_n", 0.0, 100.0, pick(rs::kLateralGustN, e.lateral_gust_n));
  e.lateral_gust_time_constant_s =
      real_in(r, m, p, "lateral_gust_time_constant_s", 0.0, true, 10.0, false,
              pick(rs::kLateralGustTimeConstantS, e.lateral_gust_time_constant_s));
  e.floor_roughness_radps = r.real_or(m, p, "floor_roughness_radps", 0.0, 10.0,
                                      pick(rs::kFloorRoughnessRadps, e.floor_roughness_radps));
}

}  // namespace adpilot::runtime::config
