// The gain from a raw window with the steering servo in the model (window_learning.hpp,
// WindowLearningResult::servo): steps 2–4 on z = (x, δ), the best 4-entry gain, the gain's
// spread over the parameters' 1σ ellipsoid.
#include <Eigen/Eigenvalues>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/partial_state_gain.hpp"
#include "window_learning_detail.hpp"

namespace adpilot::ident::detail {
namespace {

// The gain's spread over the parameters' 1σ ellipsoid (WindowLearningConfig::max_gain_spread):
// the best 4-entry gain of the model at each point log θ̂ ± √λ_i·v_i, from K. +inf when the
// covariance is missing or a point's Newton iteration finds no stabilising gain.
double gain_spread(const WindowLearningConfig& c, const WindowLearningResult& res) {
  const Eigen::MatrixXd& cov = res.ident.log_covariance;
  const auto p = static_cast<Eigen::Index>(res.ident.parameters.size());
  if (cov.rows() != p || cov.cols() != p || p == 0) {
    return std::numeric_limits<double>::infinity();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  const Eigen::MatrixXd q = c.q;
  double spread = 0.0;
  for (Eigen::Index i = 0; i < p; ++i) {
    const double sd = std::sqrt(std::max(0.0, eig.eigenvalues()(i)));
    for (const double sign : {-1.0, 1.0}) {
      std::vector<double> values;
      for (Eigen::Index j = 0; j < p; ++j) {
        values.push_back(res.ident.parameters[static_cast<std::size_t>(j)].value *
                         std::exp(sign * sd * eig.eigenvectors()(j, i)));
      }
      model::LateralParams params = res.ident.params;
      double tau = res.ident.servo_time_constant_s;
      set_parameters(c.ident.fit, values, &params, &tau);
      const model::ServoLateralModel m = model::zoh_servo_lateral_model(params, tau);
      const math::PartialStateGain g = math::best_partial_state_gain(
          Eigen::MatrixXd(m.a), Eigen::MatrixXd(m.b), q, c.r, Eigen::RowVectorXd(res.k));
      if (!std::isfinite(g.cost)) {
        return std::numeric_limits<double>::infinity();
      }
      spread = std::max(spread, (g.k - Eigen::RowVectorXd(res.k)).norm() / res.k.norm());
    }
  }
  return spread;
}

}  // namespace

// Steps 2–4 with the steering servo: the 5-state model z = (x, δ) of the fit.
StepResult learn_with_servo(const WindowData& d, const WindowLearningConfig& c,
                            WindowLearningResult& res) {
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  using Gain5 = Eigen::Matrix<double, 1, 5>;
  res.servo = true;
  const double tau = res.ident.servo_time_constant_s;
  const model::ServoLateralModel zoh = model::zoh_servo_lateral_model(res.ident.params, tau);
  res.servo_f = zoh.a;
  res.servo_g = zoh.b;
  Mat5 q5 = Mat5::Zero();  // the cost (7) is on x; δ is not weighted
  q5.topLeftCorner<4, 4>() = c.q;
  // Step 2: Algorithm 1 on (F, G) from [K0 0], or the Riccati start.
  Gain5 k_start = Gain5::Zero();
  k_start.head<4>() = c.k0;
  res.k0_stabilises_identified = math::is_schur(zoh.a - zoh.b * k_start);
  if (!res.k0_stabilises_identified && !riccati_gain<5>(zoh.a, zoh.b, q5, c.r, &k_start)) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   "K0 does not stabilise the identified model (with the servo) and the Riccati "
                   "iteration did not settle"};
  }
  res.k_initial = k_start.head<4>();
  Eigen::MatrixXd k_model, p_model;
  if (StepResult r = run_algorithm1(zoh.a, zoh.b, q5, c, k_start, res, &k_model, &p_model)) {
    return r;
  }
  res.k_servo_model = k_model;
  // Step 3: Algorithm 2 on the smoother's z.
  const model::ServoLateralModel cont =
      model::continuous_servo_lateral_model(res.ident.params, tau);
  Eigen::Matrix<double, 5, 1> z0;
  z0 << res.ident.x0, res.ident.delta0_rad;
  const LearningGrid grid = learning_grid(d, c.nominal.sample_time_s, c.max_interval_deviation);
  const std::vector<Eigen::Matrix<double, 5, 1>> z =
      rts_smooth_n<5>(d, cont.a, cont.b, z0, c.smoother_initial_std, process_noise(c),
                      c.ident.sigma_fix_m, c.ident.sigma_gyro_radps, grid.times);
  for (const auto& zk : z) {
    res.smoothed_states.emplace_back(zk.head<4>());
  }
  Mat5 p_learned;
  if (StepResult r = run_algorithm2<5>(grid, c, q5, z, k_start, res, &res.k_servo, &p_learned)) {
    return r;
  }
  res.relative_disagreement = (res.k_servo - res.k_servo_model).norm() / res.k_servo_model.norm();
  if (!(res.relative_disagreement <= c.agreement_tolerance)) {
    return Refusal{WindowLearningStatus::kDisagree,
                   "Algorithm 2 and Algorithm 1 on the identified model differ by " +
                       number(res.relative_disagreement) + " (relative), more than " +
                       number(c.agreement_tolerance)};
  }
  // Step 4: the best gain on x alone, from the learned gain without its δ entry (else K0).
  const Eigen::MatrixXd f = zoh.a, g = zoh.b, q = c.q;
  Eigen::RowVectorXd start = res.k_servo.head<4>();
  if (!std::isfinite(math::partial_state_cost(f, g, q, c.r, start))) {
    start = c.k0;
  }
  const math::PartialStateGain best = math::best_partial_state_gain(f, g, q, c.r, start);
  res.partial_cost = best.cost;
  res.partial_iterations = best.iterations;
  if (!std::isfinite(best.cost)) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   "neither the learned gain without its servo entry nor K0 stabilises the "
                   "identified model: no 4-entry gain to start from"};
  }
  res.k = best.k;
  res.k_model = res.k;
  Eigen::Matrix<double, 1, 5> kz = Eigen::Matrix<double, 1, 5>::Zero();
  kz.head<4>() = res.k;
  const Mat5 closed = zoh.a - zoh.b * kz;
  res.rho_closed_loop = math::spectral_radius(closed);
  const Mat5 qz = q5 + kz.transpose() * c.r * kz;
  res.p = math::solve_discrete_lyapunov(closed, qz).topLeftCorner(4, 4);
  res.gain_spread = gain_spread(c, res);
  if (!(res.gain_spread <= c.max_gain_spread)) {
    res.ident.status = IdentStatus::kNotIdentifiable;
    std::string params;
    for (const ParameterEstimate& e : res.ident.parameters) {
      params += (params.empty() ? "" : ", ") + std::string(to_string(e.which)) + " = " +
                number(e.value) + " ± " + number(e.std_error);
    }
    return Refusal{WindowLearningStatus::kIdentificationRefused,
                   "the gain is not determined: it moves by " + number(100.0 * res.gain_spread) +
                       " % over the parameters' 1σ ellipsoid (" + params + "), more than " +
                       number(100.0 * c.max_gain_spread) + " %"};
  }
  if (!(res.rho_closed_loop <= c.max_closed_loop_rho)) {
    return Refusal{WindowLearningStatus::kClosedLoopMargin,
                   "rho(F - G [K 0]) = " + number(res.rho_closed_loop) + " exceeds " +
                       number(c.max_closed_loop_rho)};
  }
  return std::nullopt;
}

}  // namespace adpilot::ident::detail
