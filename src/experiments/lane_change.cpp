// The simulated lane-change experiments: full state (Algorithm 2) and output feedback
// (Algorithm 4).
#include "adpilot/experiments/lane_change.hpp"

#include <Eigen/QR>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/random.hpp"
#include "adpilot/math/state_reconstruction.hpp"

namespace adpilot::experiments {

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

std::string validate(const OutputFeedbackLaneChangeConfig& c) {
  std::string error = validate(c.base);
  if (!error.empty()) {
    return error;
  }
  if (!c.q_y_diag.allFinite() || c.q_y_diag.minCoeff() < 0.0) {
    return "output feedback q (on y) entries must be finite and >= 0";
  }
  if (c.k0 && !c.k0->allFinite()) {
    return "output feedback k0 must be finite";
  }
  if (c.base.learning_steps < 3) {
    return "control learning_samples must be >= 3 for output feedback (N = 2 rows fill z)";
  }
  return {};
}

namespace {

using OfbZ = OutputFeedbackLearner::Z;
using OfbInput = OutputFeedbackLearner::Input;
using OfbOutput = OutputFeedbackLearner::Output;

Eigen::Matrix<double, 2, 4> lateral_and_heading() {
  Eigen::Matrix<double, 2, 4> c = Eigen::Matrix<double, 2, 4>::Zero();
  c(0, 0) = 1.0;  // y1 = x1, lateral displacement
  c(1, 2) = 1.0;  // y2 = x3, orientation error
  return c;
}

// Plant and controller u = −K̃z together on [x; z] (10 states): stable iff the dynamic
// controller stabilises the car, whether or not K̃ = KΘ for some K.
double closed_loop_radius(const model::LateralModel& plant, const Eigen::Matrix<double, 2, 4>& c,
                          const OutputGain& k) {
  Eigen::Matrix<double, 10, 10> f;
  for (int col = 0; col < 10; ++col) {
    const Eigen::Matrix<double, 10, 1> xi = Eigen::Matrix<double, 10, 1>::Unit(col);
    const Eigen::Vector4d x = xi.head<4>();
    const OfbZ z = xi.tail<6>();
    const OfbInput u = -k * z;
    f.col(col).head<4>() = plant.a * x + plant.b * u(0);
    f.col(col).tail<6>() = OutputFeedbackLearner::shift(z, u, c * x);
  }
  return math::spectral_radius(f);
}

// u_k = −K̃·z_k (+ η_k) from x0, with the history u = 0, y = Cx0 before k = 0.
OutputTrajectory output_closed_loop(const model::LateralModel& plant,
                                    const Eigen::Matrix<double, 2, 4>& c, const OutputGain& k,
                                    const Eigen::Vector4d& x0, int steps,
                                    const adp::SumOfSinusoids* eta) {
  OutputTrajectory t;
  t.x.reserve(steps + 1);
  t.y.reserve(steps);
  t.u.reserve(steps);
  Eigen::Vector4d x = x0;
  OfbZ z = OfbZ::Zero();
  for (int i = 0; i < 2; ++i) {
    z = OutputFeedbackLearner::shift(z, OfbInput::Zero(), c * x0);
  }
  t.x.push_back(x);
  for (int step = 0; step < steps; ++step) {
    const Eigen::Vector2d y = c * x;
    double u = -(k * z)(0);
    if (eta != nullptr) {
      u += eta->value(0, step);
    }
    z = OutputFeedbackLearner::shift(z, OfbInput::Constant(u), y);
    x = plant.a * x + plant.b * u;
    t.y.push_back(y);
    t.u.push_back(u);
    t.x.push_back(x);
  }
  return t;
}

double output_cost(const OutputTrajectory& t, const Eigen::Vector2d& q_y_diag, double r) {
  double j = 0.0;
  for (std::size_t k = 0; k < t.u.size(); ++k) {
    j += t.y[k].dot(q_y_diag.cwiseProduct(t.y[k])) + r * t.u[k] * t.u[k];
  }
  return j;
}

}  // namespace

OutputFeedbackLaneChangeResult run_output_feedback_lane_change(
    const OutputFeedbackLaneChangeConfig& c) {
  const std::string error = validate(c);
  if (!error.empty()) {
    throw std::invalid_argument(error);
  }
  const LaneChangeConfig& b = c.base;
  const model::LateralModel plant = model::discrete_lateral_model(b.car, b.discretisation);
  const Eigen::Matrix<double, 2, 4> cm = lateral_and_heading();
  OutputFeedbackLaneChangeResult out;
  out.theta = math::state_reconstruction(plant.a, plant.b, cm, 2).theta;
  out.k0_from_state_gain = !c.k0.has_value();
  out.k0 = c.k0 ? *c.k0 : OutputGain(b.k0 * out.theta);
  out.spectral_radius_k0 = closed_loop_radius(plant, cm, out.k0);
  if (out.spectral_radius_k0 >= 1.0) {
    std::ostringstream s;
    s << "K0 on z does not stabilise the simulated car (" << model::to_string(b.discretisation)
      << " form): rho of plant and controller = " << out.spectral_radius_k0;
    throw std::invalid_argument(s.str());
  }
  // Model-based truth, Algorithm 3 (cost CᵀQC). It needs a stabilising state gain to start from
  // (its answer, the DARE's stabilising solution, does not depend on which): the full-state K0
  // when it stabilises, else the least-squares state image K̃0Θ⁺ of K̃0.
  const Eigen::Matrix2d q_y = c.q_y_diag.asDiagonal();
  const Eigen::Matrix<double, 1, 1> r = Eigen::Matrix<double, 1, 1>::Constant(b.r);
  LaneGain k_start = b.k0;
  if (!math::is_schur(plant.a - plant.b * k_start)) {
    // Θ⁺ as the minimum-norm solution of Θ·X = I (Eigen 3.3 gives a fixed-size pseudoInverse()
    // Θ's own 4×6 shape and refuses the product; solve() is right on 3.3 and 3.4).
    k_start =
        out.k0 * out.theta.completeOrthogonalDecomposition().solve(Eigen::Matrix4d::Identity());
    if (!math::is_schur(plant.a - plant.b * k_start)) {
      throw std::invalid_argument(
          "no stabilising state gain to start the model-based Algorithm 3 from: control k0 does "
          "not stabilise the simulated car and neither does K0-tilde * pinv(Theta)");
    }
  }
  const auto truth =
      math::policy_iteration_output(plant.a, plant.b, cm, q_y, r, k_start, {1e-12, 200});
  out.k_star = truth.k;
  out.k_star_theta = truth.k * out.theta;

  // Training: u = −K̃0·z + η (Algorithm 4, step 1); the learner sees the outputs with noise.
  const Eigen::Vector4d x0(b.lane_width_m, 0.0, 0.0, 0.0);
  const adp::SumOfSinusoids eta(b.exploration, b.car.sample_time_s);
  out.training = output_closed_loop(plant, cm, out.k0, x0, b.learning_steps, &eta);
  math::Random noise(b.noise_seed);
  for (auto& y : out.training.y) {
    y(0) += b.measurement_noise_std * noise.normal();
    y(1) += b.measurement_noise_std * noise.normal();
  }
  OutputFeedbackLearner learner(q_y, r, c.learner);
  for (int k = 0; k < b.learning_steps; ++k) {
    learner.add_sample(OfbInput::Constant(out.training.u[k]), out.training.y[k]);
  }
  out.samples = learner.sample_count();
  const auto learned = learner.learn(out.k0);
  out.status = learned.status;
  out.message = learned.message;
  out.iterations = learned.iterations;
  out.converged = learned.converged;
  out.rank = learned.rank;
  out.k_learned = learned.ok() ? learned.k : out.k0;  // a failed learning keeps K̃0
  out.relative_error = (out.k_learned - out.k_star_theta).norm() / out.k_star_theta.norm();
  out.spectral_radius_learned = closed_loop_radius(plant, cm, out.k_learned);

  out.test_k0 = output_closed_loop(plant, cm, out.k0, x0, b.test_steps, nullptr);
  out.test_learned = output_closed_loop(plant, cm, out.k_learned, x0, b.test_steps, nullptr);
  out.cost_k0 = output_cost(out.test_k0, c.q_y_diag, b.r);
  out.cost_learned = output_cost(out.test_learned, c.q_y_diag, b.r);
  out.cost_star = output_cost(
      output_closed_loop(plant, cm, out.k_star_theta, x0, b.test_steps, nullptr), c.q_y_diag, b.r);
  return out;
}

}  // namespace adpilot::experiments
