// Independent truth for the identification tests: the true ZOH lateral model of eqs. (1)–(2)
// (model::zoh_lateral_model, a different code path from ident's own simulation) integrated on a
// 0.5 ms grid, so control ticks (t_s = 0.083 s = 166 steps), fixes (16 Hz = 125 steps) and gyro
// samples (100 Hz = 20 steps) all fall on it exactly; seeded Gaussian sensor noise; the steering
// u = −K0·x + η (sum of sinusoids, adp::SumOfSinusoids), clipped at ±30°, from the true state.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/ident/raw_window.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/math/random.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/default_car.hpp"

namespace adpilot::test {

struct WindowSim {
  model::LateralParams car = [] {
    model::LateralParams p = default_car();
    p.speed_mps = 0.2903;
    return p;
  }();
  int samples = 100;  // control intervals (transitions) in the window
  double sigma_fix_m = 0.02;
  double sigma_gyro_radps = 0.01;
  double quantum_m = 0.001;    // Marvelmind reports whole millimetres
  double amplitude_rad = 0.2;  // exploration amplitude (report: 0.2 rad)
  double max_steering_rad = 0.5235987755982988;
  double gyro_scale = 1.0;  // 10 = a gyro the model does not describe
  bool zero_input = false;  // u ≡ 0 and x0 = 0: the outputs are pure noise
  // A first-order steering servo, τ·δ̇ = u − δ (0 = none): per 0.5 ms step δ moves exactly
  // toward u and eq. (1) is driven by δ's mean over the step (an O(h²) scheme, independent of
  // the identification's 5-state matrix exponential).
  double servo_tau_s = 0.0;
  // Fix-synchronous ticks (runtime.tick_sync: fix): tick k at the fix nearest to k·t_s (16 Hz
  // fixes, a 12 Hz loop: ticks 62.5 or 125 ms apart), else on the grid k·t_s.
  bool fix_synchronous = false;
  Eigen::RowVector4d k0{0.0047, -0.0447, 2.0002, 0.0002};  // the report's K0 (Table 2)
  Eigen::Vector4d x0{0.3, 0.0, 0.0, 0.0};
  std::uint64_t seed = 1;
};

constexpr int kStepsPerControl = 166;  // 0.083 s / 0.5 ms
constexpr int kStepsPerFix = 125;      // 1/16 s
constexpr int kStepsPerGyro = 20;      // 1/100 s
constexpr double kStep = 0.0005;

// `states`, when given, receives the true state at every control tick and at the window's end.
inline ident::RawWindow simulate_window(const WindowSim& s,
                                        std::vector<Eigen::Vector4d>* states = nullptr) {
  model::LateralParams fine = s.car;
  fine.sample_time_s = kStep;
  const model::LateralModel plant = model::zoh_lateral_model(fine);
  adp::ExplorationConfig ex;
  ex.amplitude = s.amplitude_rad;
  ex.seed = s.seed;
  const adp::SumOfSinusoids eta(ex, s.car.sample_time_s);
  math::Random rng(s.seed * 7919 + 17);
  ident::RawWindow w;
  w.metadata = {{"vehicle", "sim"},
                {"speed_bin", "0"},
                {"k0", "0.0047,-0.0447,2.0002,0.0002"},
                {"sigma_fix_m", std::to_string(s.sigma_fix_m)},
                {"sigma_gyro_radps", std::to_string(s.sigma_gyro_radps)},
                {"software_version", "test"}};
  Eigen::Vector4d x = s.zero_input ? Eigen::Vector4d::Zero() : s.x0;
  double u = 0.0;
  double delta = 0.0;  // the road wheel, at rest
  // The step of tick k (k = samples: the window's end).
  const auto tick_step = [&s](long k) {
    const long grid = k * kStepsPerControl;
    return s.fix_synchronous ? std::lround(static_cast<double>(grid) / kStepsPerFix) * kStepsPerFix
                             : grid;
  };
  const long steps = tick_step(s.samples);
  long k = 0;
  for (long i = 0; i <= steps; ++i) {
    const double t = static_cast<double>(i) * kStep;
    const bool tick = i == tick_step(k);
    if (states != nullptr && tick) {
      states->push_back(x);
    }
    if (tick && i < steps) {
      u = s.zero_input ? 0.0 : -(s.k0 * x)(0) + eta.value(0, k);
      u = std::clamp(u, -s.max_steering_rad, s.max_steering_rad);
      w.u.push_back({t, u});
      w.v.push_back({t, s.car.speed_mps});
    }
    if (tick) {
      ++k;
    }
    if (i % kStepsPerFix == 0) {
      const double y = x(0) + s.sigma_fix_m * rng.normal();
      w.y.push_back({t, std::round(y / s.quantum_m) * s.quantum_m});
    }
    if (i % kStepsPerGyro == 0) {
      w.r.push_back({t, s.gyro_scale * x(3) + s.sigma_gyro_radps * rng.normal()});
    }
    if (s.servo_tau_s > 0.0) {
      const double decay = std::exp(-kStep / s.servo_tau_s);
      const double mean = u + (delta - u) * (s.servo_tau_s / kStep) * (1.0 - decay);
      x = plant.a * x + plant.b * mean;
      delta = u + (delta - u) * decay;
    } else {
      x = plant.a * x + plant.b * u;
    }
  }
  return w;
}

// K* of the true car at t_s: Algorithm 1 (math::policy_iteration) on its exact ZOH model.
inline Eigen::RowVector4d true_optimal_gain(const WindowSim& s) {
  const model::LateralModel m = model::zoh_lateral_model(s.car);
  const auto pi = math::policy_iteration(m.a, m.b, Eigen::Matrix4d::Identity(),
                                         Eigen::MatrixXd::Identity(1, 1), s.k0, {1e-13, 200});
  return pi.k;
}

}  // namespace adpilot::test
