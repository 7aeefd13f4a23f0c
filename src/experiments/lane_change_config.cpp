// config/sim.yaml → experiments::LaneChangeConfig.
#include "adpilot/experiments/lane_change_config.hpp"

#include "adpilot/math/constants.hpp"
#include "adpilot/runtime/config_keys.hpp"
#include "adpilot/runtime/yaml_reader.hpp"

namespace adpilot::experiments {

LaneChangeConfig load_lane_change_config(const std::string& path) {
  const runtime::YamlReader y(path);
  // The file may also be a daemon configuration (config/sim.yaml is both): the daemon's sections
  // and keys are accepted here and checked by load_daemon_config().
  y.check_sections(runtime::config_keys::kSections);
  LaneChangeConfig c;

  const auto v = y.section("vehicle", runtime::config_keys::kVehicle);
  c.car.mass_kg = y.number(v, "vehicle", "mass_kg", 0.05, 5000.0);
  c.car.yaw_inertia_kgm2 = y.number(v, "vehicle", "yaw_inertia_kgm2", 1e-5, 1e4);
  c.car.cornering_front_n_per_rad = y.number(v, "vehicle", "cornering_front_n_per_rad", 1e-3, 1e6);
  c.car.cornering_rear_n_per_rad = y.number(v, "vehicle", "cornering_rear_n_per_rad", 1e-3, 1e6);
  c.car.cg_to_front_m = y.number(v, "vehicle", "cg_to_front_m", 1e-3, 10.0);
  c.car.cg_to_rear_m = y.number(v, "vehicle", "cg_to_rear_m", 1e-3, 10.0);
  c.car.speed_mps = y.number(v, "vehicle", "speed_mps", 0.01, 100.0);

  const auto lane = y.section("lane", runtime::config_keys::kLane);
  c.lane_width_m = y.number(lane, "lane", "width_m", 0.05, 10.0);

  const auto ctl = y.section("control", runtime::config_keys::kControl);
  c.car.sample_time_s = y.number(ctl, "control", "sample_time_s", 1e-3, 1.0);
  const auto k0 = y.numbers(ctl, "control", "k0", 4, -1e6, 1e6);
  c.k0 << k0[0], k0[1], k0[2], k0[3];
  const auto q = y.numbers(ctl, "control", "q_diag", 4, 0.0, 1e9);
  c.q_diag << q[0], q[1], q[2], q[3];
  c.r = y.numbers(ctl, "control", "r_diag", 1, 1e-9, 1e9)[0];
  c.learning_steps = static_cast<int>(y.integer(ctl, "control", "learning_samples", 1, 1000000));
  c.learner.epsilon = y.number(ctl, "control", "epsilon", 1e-15, 1e3);
  c.learner.max_iterations = static_cast<int>(y.integer(
      ctl, "control", "max_iterations", 1, adp::StateFeedbackLearner<4, 1>::kMaxIterations));

  const auto ex = y.section("exploration", runtime::config_keys::kExploration);
  c.exploration.amplitude = y.number(ex, "exploration", "amplitude_rad", 0.0, 1.0);
  const double nyquist = math::kPi / c.car.sample_time_s;
  c.exploration.omega_min_rad_s = y.number(ex, "exploration", "omega_min_rad_s", 1e-6, nyquist);
  c.exploration.omega_max_rad_s = y.number(ex, "exploration", "omega_max_rad_s",
                                           c.exploration.omega_min_rad_s, nyquist * (1.0 - 1e-9));
  c.exploration.count = static_cast<int>(
      y.integer(ex, "exploration", "count", 1, adp::SumOfSinusoids::kMaxSinusoids));
  c.exploration.seed = y.unsigned_integer(ex, "exploration", "seed");

  const auto s = y.section("sim", runtime::config_keys::kSim);
  const std::string form = y.text(s, "sim", "discretisation", {"zoh", "euler"});
  model::parse_discretisation(form, &c.discretisation);
  c.test_steps = static_cast<int>(y.integer(s, "sim", "test_steps", 1, 1000000));
  c.measurement_noise_std = y.number(s, "sim", "measurement_noise_std", 0.0, 1.0);
  c.noise_seed = y.unsigned_integer(s, "sim", "seed");

  const std::string error = validate(c);
  if (!error.empty()) {
    throw runtime::ConfigError(path + ": " + error);
  }
  return c;
}

}  // namespace adpilot::experiments
