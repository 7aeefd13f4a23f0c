// The simulator's effects as the bridge takes them from the configuration (bridge.hpp): range
// checks for a SimConfig built in code (the loader has checked a file's already), the plant's
// part for SimVehicle, and the seeded processes of the sensors and disturbances.
#include <cmath>
#include <stdexcept>
#include <string>

#include "adpilot/sim/bridge.hpp"

namespace adpilot::sim {
namespace {

void require_in(double v, double lo, double hi, bool lo_open, bool hi_open, const char* key) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (!ok) {
    throw std::invalid_argument("simulator: sim." + std::string(key) + " must be in " +
                                (lo_open ? "(" : "[") + std::to_string(lo) + ", " +
                                std::to_string(hi) + (hi_open ? ")" : "]"));
  }
}

}  // namespace

PlantEffects plant_effects(const runtime::SimEffects& e) {
  require_in(e.servo_time_constant_s, 0.0, 1.0, false, false, "servo_time_constant_s");
  require_in(e.tyre_friction_mu, 0.0, 2.0, true, false, "tyre_friction_mu");
  require_in(e.gyro_bias_radps, -1.0, 1.0, false, false, "gyro_bias_radps");
  require_in(e.gyro_bias_walk_radps_per_sqrt_s, 0.0, 1.0, false, false,
             "gyro_bias_walk_radps_per_sqrt_s");
  require_in(e.position_noise_correlation_s, 0.0, 10.0, false, false,
             "position_noise_correlation_s");
  require_in(e.position_dropout_probability, 0.0, 1.0, false, true, "position_dropout_probability");
  require_in(e.position_dropout_burst_s, 0.0, 10.0, false, false, "position_dropout_burst_s");
  require_in(e.lateral_gust_n, 0.0, 100.0, false, false, "lateral_gust_n");
  require_in(e.lateral_gust_time_constant_s, 0.0, 10.0, true, false,
             "lateral_gust_time_constant_s");
  require_in(e.floor_roughness_radps, 0.0, 10.0, false, false, "floor_roughness_radps");
  PlantEffects p;
  p.servo_time_constant_s = e.servo_time_constant_s;
  p.tyre = e.tyre == runtime::SimEffects::Tyre::kFiala ? TyreModel::kFiala : TyreModel::kLinear;
  p.friction_mu = e.tyre_friction_mu;
  return p;
}

SimBridge::EffectProcesses SimBridge::effect_processes(const runtime::SimConfig& sim,
                                                       double control_period_s) {
  const runtime::SimEffects& e = sim.effects;
  return EffectProcesses{
      GaussMarkov(sim.position_noise_m, e.position_noise_correlation_s),
      GaussMarkov(sim.position_noise_m, e.position_noise_correlation_s),
      FixDropout(e.position_dropout_probability, e.position_dropout_burst_s, sim.seed),
      GyroBias(e.gyro_bias_radps, e.gyro_bias_walk_radps_per_sqrt_s, sim.seed),
      DisturbanceSource(e.lateral_gust_n, e.lateral_gust_time_constant_s, e.floor_roughness_radps,
                        control_period_s, sim.seed)};
}

}  // namespace adpilot::sim
