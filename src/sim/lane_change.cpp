// The simulated full-state lane-change experiment.
#include "adpilot/sim/lane_change.hpp"

#include <limits>
#include <sstream>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/random.hpp"

namespace adpilot::sim {

std::string validate(const LaneChangeConfig& c) {
  std::string error = model::validate(c.car);
  if (!error.empty()) {
    return "vehicle: " + error;
  }
  std::ostringstream s;
  if (!(c.lane_width_m > 0.0 && c.lane_width_m <= 10.0)) {
    s << "lane width_m = " << c.lane_width_m << " is outside (0, 10]";
  } else if (!c.k0.allFinite()) {
    s << "control k0 must be finite";
  } else if (!c.q_diag.allFinite() || c.q_diag.minCoeff() < 0.0) {
    s << "control q_diag entries must be finite and >= 0";
  } else if (!(c.r > 0.0) || !std::isfinite(c.r)) {
    s << "control r_diag = " << c.r << " must be > 0";
  } else if (c.learning_steps < 1 || c.learning_steps > 1000000) {
    s << "control learning_samples = " << c.learning_steps << " is outside [1, 1000000]";
  } else if (c.test_steps < 1 || c.test_steps > 1000000) {
    s << "sim test_steps = " << c.test_steps << " is outside [1, 1000000]";
  } else if (!(c.measurement_noise_std >= 0.0) || !std::isfinite(c.measurement_noise_std)) {
    s << "sim measurement_noise_std = " << c.measurement_noise_std << " must be >= 0";
  } else {
    error = adp::validate(c.exploration, c.car.sample_time_s);
    if (!error.empty()) {
      s << "exploration: " << error;
    }
  }
  return s.str();
}

namespace {

// Closed-loop run u = −K·x (+ η when exploring) from x0; returns the trajectory and J of eq. (7).
Trajectory closed_loop(const model::LateralModel& plant, const LaneGain& k,
                       const Eigen::Vector4d& x0, int steps, const adp::SumOfSinusoids* eta) {
  Trajectory t;
  t.x.reserve(steps + 1);
  t.u.reserve(steps);
  Eigen::Vector4d x = x0;
  t.x.push_back(x);
  for (int step = 0; step < steps; ++step) {
    double u = -(k * x)(0);
    if (eta != nullptr) {
      u += eta->value(0, step);
    }
    x = plant.a * x + plant.b * u;
    t.u.push_back(u);
    t.x.push_back(x);
  }
  return t;
}

double cost(const Trajectory& t, const Eigen::Vector4d& q_diag, double r) {
  double j = 0.0;
  for (std::size_t k = 0; k < t.u.size(); ++k) {
    j += t.x[k].dot(q_diag.cwiseProduct(t.x[k])) + r * t.u[k] * t.u[k];
  }
  return j;
}

}  // namespace

LaneChangeResult run_lane_change(const LaneChangeConfig& c) {
  const std::string error = validate(c);
  if (!error.empty()) {
    throw std::invalid_argument(error);
  }
  const model::LateralModel plant = model::discrete_lateral_model(c.car, c.discretisation);
  LaneChangeResult out;
  out.k0 = c.k0;
  out.spectral_radius_k0 = math::spectral_radius(plant.a - plant.b * c.k0);
  if (out.spectral_radius_k0 >= 1.0) {
    std::ostringstream s;
    s << "K0 does not stabilise the simulated car (" << model::to_string(c.discretisation)
      << " form): rho(A - B K0) = " << out.spectral_radius_k0;
    throw std::invalid_argument(s.str());
  }
  const Eigen::Matrix4d q = c.q_diag.asDiagonal();
  const Eigen::Matrix<double, 1, 1> r = Eigen::Matrix<double, 1, 1>::Constant(c.r);
  const auto truth = math::policy_iteration(plant.a, plant.b, q, r, c.k0, {1e-12, 100});
  out.k_star = truth.k;

  // Training: u = −K0·x + η (Algorithm 2, step 1), states seen through measurement noise.
  const Eigen::Vector4d x0(c.lane_width_m, 0.0, 0.0, 0.0);
  const adp::SumOfSinusoids eta(c.exploration, c.car.sample_time_s);
  out.training = closed_loop(plant, c.k0, x0, c.learning_steps, &eta);
  adp::StateFeedbackLearner<4, 1> learner(q, r, c.learner);
  math::Random noise(c.noise_seed);
  auto measured = [&](const Eigen::Vector4d& x) {
    Eigen::Vector4d m = x;
    for (int i = 0; i < 4; ++i) {
      m(i) += c.measurement_noise_std * noise.normal();
    }
    return m;
  };
  Eigen::Vector4d xm = measured(out.training.x[0]);
  for (int k = 0; k < c.learning_steps; ++k) {
    const Eigen::Vector4d xm_next = measured(out.training.x[k + 1]);
    learner.add_sample(xm, Eigen::Matrix<double, 1, 1>::Constant(out.training.u[k]), xm_next);
    xm = xm_next;
  }
  const auto learned = learner.learn(c.k0);
  out.status = learned.status;
  out.message = learned.message;
  out.iterations = learned.iterations;
  out.converged = learned.converged;
  out.rank = learned.rank;
  // A failed learning keeps K0, as the daemon does.
  out.k_learned = learned.ok() ? LaneGain(learned.k) : c.k0;
  out.relative_error = (out.k_learned - out.k_star).norm() / out.k_star.norm();
  out.spectral_radius_learned = math::spectral_radius(plant.a - plant.b * out.k_learned);

  // Tests from the same start, without exploration.
  out.test_k0 = closed_loop(plant, c.k0, x0, c.test_steps, nullptr);
  out.test_learned = closed_loop(plant, out.k_learned, x0, c.test_steps, nullptr);
  out.cost_k0 = cost(out.test_k0, c.q_diag, c.r);
  out.cost_learned = cost(out.test_learned, c.q_diag, c.r);
  auto infinite = [&](const LaneGain& k) {
    const Eigen::MatrixXd p =
        math::solve_discrete_lyapunov(plant.a - plant.b * k, q + k.transpose() * r * k);
    return x0.dot(p * x0);
  };
  out.cost_infinite_k0 = infinite(c.k0);
  out.cost_infinite_star = infinite(out.k_star);
  out.cost_infinite_learned = out.spectral_radius_learned < 1.0
                                  ? infinite(out.k_learned)
                                  : std::numeric_limits<double>::infinity();
  return out;
}

}  // namespace adpilot::sim
