// The simulator's default car (config/sim.yaml) as fixed numbers, for tests whose known answers
// (SciPy values) were computed for exactly these parameters.
#pragma once

#include "adpilot/model/lateral.hpp"

namespace adpilot::test {

inline model::LateralParams default_car() {
  model::LateralParams p;
  p.mass_kg = 3.0;
  p.yaw_inertia_kgm2 = 0.077;
  p.cornering_front_n_per_rad = 5.0;
  p.cornering_rear_n_per_rad = 5.0;
  p.cg_to_front_m = 0.156;
  p.cg_to_rear_m = 0.156;
  p.speed_mps = 0.3;
  p.sample_time_s = 0.083;
  return p;
}

}  // namespace adpilot::test
