// The gain from one raw window: identified model → RTS smoother → Algorithm 2, cross-checked by
// Algorithm 1 on the identified model, with a closed-loop margin (ρ ≤ max_closed_loop_rho).
#include "adpilot/ident/window_learning.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/partial_state_gain.hpp"
#include "ident_detail.hpp"

namespace adpilot::ident {
namespace {

using detail::number;

// Gain of the Riccati difference equation iterated from P = Q until it settles (value
// iteration): a stabilising start for Hewer's iteration when K0 does not stabilise the identified
// model. Returns false when it does not settle.
template <int N>
bool riccati_gain(const detail::StateMatrix<N>& a, const detail::StateVector<N>& b,
                  const detail::StateMatrix<N>& q, double r, Eigen::Matrix<double, 1, N>* k) {
  detail::StateMatrix<N> p = q;
  for (int i = 0; i < 100000; ++i) {
    const double s = r + b.dot(p * b);
    const Eigen::Matrix<double, 1, N> gain = (b.transpose() * p * a) / s;
    detail::StateMatrix<N> next = q + a.transpose() * p * a - a.transpose() * p * b * gain;
    next = 0.5 * (next + next.transpose()).eval();
    const double change = (next - p).norm();
    p = next;
    if (!p.allFinite()) {
      return false;
    }
    if (change <= 1e-13 * std::max(1.0, p.norm())) {
      *k = (b.transpose() * p * a) / (r + b.dot(p * b));
      return true;
    }
  }
  return false;
}

}  // namespace

const char* to_string(WindowLearningStatus s) {
  switch (s) {
    case WindowLearningStatus::kAccepted:
      return "accepted";
    case WindowLearningStatus::kBadConfig:
      return "bad_config";
    case WindowLearningStatus::kIdentificationRefused:
      return "identification_refused";
    case WindowLearningStatus::kModelBasedFailed:
      return "model_based_failed";
    case WindowLearningStatus::kLearnerRefused:
      return "learner_refused";
    case WindowLearningStatus::kDisagree:
      return "algorithms_disagree";
    case WindowLearningStatus::kClosedLoopMargin:
      return "closed_loop_margin";
  }
  return "?";
}

std::string WindowLearningResult::reason() const {
  if (status == WindowLearningStatus::kIdentificationRefused) {
    return to_string(ident.status);
  }
  return to_string(status);
}

std::string validate(const WindowLearningConfig& c) {
  if (const std::string e = model::validate(c.nominal); !e.empty()) {
    return "vehicle: " + e;
  }
  if (std::string e = validate(c.ident); !e.empty()) {
    return e;
  }
  if (!c.k0.allFinite()) {
    return "k0 must be finite";
  }
  if (!(c.smoother_process_noise >= 0.0 && c.smoother_process_noise <= 1.0)) {
    return "smoother_process_noise = " + number(c.smoother_process_noise) + " is outside [0, 1]";
  }
  if (!(c.smoother_initial_std > 0.0 && c.smoother_initial_std <= 1e3)) {
    return "smoother_initial_std = " + number(c.smoother_initial_std) + " is outside (0, 1e3]";
  }
  if (!(c.agreement_tolerance > 0.0 && c.agreement_tolerance < 1.0)) {
    return "agreement_tolerance = " + number(c.agreement_tolerance) + " is outside (0, 1)";
  }
  if (!(c.max_closed_loop_rho > 0.0 && c.max_closed_loop_rho < 1.0)) {
    return "max_closed_loop_rho = " + number(c.max_closed_loop_rho) + " is outside (0, 1)";
  }
  if (!(c.max_gain_spread > 0.0 && c.max_gain_spread < 1.0)) {
    return "max_gain_spread = " + number(c.max_gain_spread) + " is outside (0, 1)";
  }
  if (!(c.max_interval_deviation > 0.0 && c.max_interval_deviation < 1.0)) {
    return "max_interval_deviation = " + number(c.max_interval_deviation) + " is outside (0, 1)";
  }
  return {};
}

namespace {

// A node of the smoother: every distinct time of a u row, of t_end or of a measurement.
template <int N>
struct SmootherNode {
  using Mat = detail::StateMatrix<N>;
  using Vec = detail::StateVector<N>;
  double t = 0.0;
  int grid = -1;  // index into the grid (u rows, then t_end), or -1
  std::size_t meas_begin = 0, meas_end = 0;
  Mat phi = Mat::Identity();  // transition from the previous node
  Vec x_pred = Vec::Zero();
  Mat p_pred = Mat::Zero();
  Vec x_filt = Vec::Zero();
  Mat p_filt = Mat::Zero();
};

// The nodes in time order, from the grid (u rows and t_end) and the measurements.
template <int N>
std::vector<SmootherNode<N>> smoother_nodes(const WindowData& d, const std::vector<double>& grid) {
  std::vector<SmootherNode<N>> nodes;
  std::size_t ig = 0, im = 0;
  while (ig < grid.size() || im < d.measurements.size()) {
    const double tg = ig < grid.size() ? grid[ig] : std::numeric_limits<double>::infinity();
    const double tm =
        im < d.measurements.size() ? d.measurements[im].t : std::numeric_limits<double>::infinity();
    const double t = std::min(tg, tm);
    if (nodes.empty() || nodes.back().t != t) {
      SmootherNode<N> n;
      n.t = t;
      n.meas_begin = n.meas_end = im;
      nodes.push_back(n);
    }
    if (tg <= tm) {
      nodes.back().grid = static_cast<int>(ig++);
    } else {
      ++im;
      nodes.back().meas_end = im;
    }
  }
  return nodes;
}

// The node's measurements (y = x1 for a fix, r = x4 for the gyro), scalar updates in order.
template <int N>
void measurement_update(const WindowData& d, SmootherNode<N>& n, double sigma_fix_m,
                        double sigma_gyro_radps) {
  using Mat = detail::StateMatrix<N>;
  using Vec = detail::StateVector<N>;
  Vec x = n.x_pred;
  Mat p = n.p_pred;
  for (std::size_t j = n.meas_begin; j < n.meas_end; ++j) {
    const Measurement& m = d.measurements[j];
    const int row = m.kind == Measurement::Kind::kFix ? 0 : 3;
    const double sigma = m.kind == Measurement::Kind::kFix ? sigma_fix_m : sigma_gyro_radps;
    const double s = p(row, row) + sigma * sigma;
    const Vec gain = p.col(row) / s;
    x += gain * (m.value - x(row));
    // Joseph form keeps P symmetric and positive semi-definite.
    Mat ikh = Mat::Identity();
    ikh.col(row) -= gain;
    p = ikh * p * ikh.transpose() + gain * gain.transpose() * (sigma * sigma);
  }
  n.x_filt = x;
  n.p_filt = 0.5 * (p + p.transpose());
}

// The smoother of rts_smooth() for N states (4, or 5 with the servo's δ).
template <int N>
std::vector<detail::StateVector<N>> rts_smooth_n(const WindowData& d,
                                                 const detail::StateMatrix<N>& ac,
                                                 const detail::StateVector<N>& bc,
                                                 const detail::StateVector<N>& x0,
                                                 double initial_std, double process_noise,
                                                 double sigma_fix_m, double sigma_gyro_radps) {
  using Mat = detail::StateMatrix<N>;
  using Vec = detail::StateVector<N>;
  std::vector<double> grid;
  for (const TimedValue& u : d.u) {
    grid.push_back(u.t);
  }
  grid.push_back(d.t_end);
  std::vector<SmootherNode<N>> nodes = smoother_nodes<N>(d, grid);

  // Forward Kalman filter.
  double u = d.u.front().value;
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    SmootherNode<N>& n = nodes[k];
    if (k == 0) {
      n.x_pred = x0;
      n.p_pred = Mat::Identity() * (initial_std * initial_std);
    } else {
      const SmootherNode<N>& prev = nodes[k - 1];
      const double dt = n.t - prev.t;
      const detail::TransitionN<N> tr = detail::zoh_transition_n<N>(ac, bc, dt);
      n.phi = tr.phi;
      n.x_pred = tr.phi * prev.x_filt + tr.gamma * u;
      n.p_pred = tr.phi * prev.p_filt * tr.phi.transpose() + Mat::Identity() * (process_noise * dt);
    }
    if (n.grid >= 0 && n.grid < static_cast<int>(d.u.size())) {
      u = d.u[static_cast<std::size_t>(n.grid)].value;  // held from this node on
    }
    measurement_update<N>(d, n, sigma_fix_m, sigma_gyro_radps);
  }

  // Backward RTS pass.
  std::vector<Vec> smoothed(nodes.size());
  smoothed.back() = nodes.back().x_filt;
  for (std::size_t k = nodes.size() - 1; k-- > 0;) {
    const SmootherNode<N>& n = nodes[k];
    const SmootherNode<N>& next = nodes[k + 1];
    // C = P_f Φᵀ P_pred⁻¹, computed as (P_pred⁻¹ Φ P_f)ᵀ with P_pred symmetric.
    const Mat c = next.p_pred.ldlt().solve(next.phi * n.p_filt).transpose();
    smoothed[k] = n.x_filt + c * (smoothed[k + 1] - next.x_pred);
  }
  std::vector<Vec> out(grid.size(), Vec::Zero());
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    if (nodes[k].grid >= 0) {
      out[static_cast<std::size_t>(nodes[k].grid)] = smoothed[k];
    }
  }
  return out;
}

}  // namespace

std::vector<Eigen::Vector4d> rts_smooth(const WindowData& d, const Eigen::Matrix4d& ac,
                                        const Eigen::Vector4d& bc, const Eigen::Vector4d& x0,
                                        double initial_std, double process_noise,
                                        double sigma_fix_m, double sigma_gyro_radps) {
  return rts_smooth_n<4>(d, ac, bc, x0, initial_std, process_noise, sigma_fix_m, sigma_gyro_radps);
}

namespace {

// The smoother's absolute process noise intensity (units²/s) from the relative setting.
double process_noise(const WindowLearningConfig& c) {
  return c.smoother_process_noise * c.ident.sigma_fix_m * c.ident.sigma_fix_m /
         c.nominal.sample_time_s;
}

// Why a step refused; no value when it passed.
struct Refusal {
  WindowLearningStatus status;
  std::string why;
};
using StepResult = std::optional<Refusal>;

// Step 2: Algorithm 1 on the identified model, from K0 or, when K0 does not stabilise it, the
// Riccati start: the model-based K the data-driven one must agree with.
StepResult model_based_gain(const WindowLearningConfig& c, WindowLearningResult& res) {
  const Eigen::Matrix4d& a = res.identified.a;
  const Eigen::Vector4d& b = res.identified.b;
  res.k0_stabilises_identified = math::is_schur(a - b * c.k0);
  res.k_initial = c.k0;
  if (!res.k0_stabilises_identified && !riccati_gain<4>(a, b, c.q, c.r, &res.k_initial)) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   "K0 does not stabilise the identified model and the Riccati iteration did not "
                   "settle"};
  }
  const Eigen::Matrix<double, 1, 1> r_mat = Eigen::Matrix<double, 1, 1>::Constant(c.r);
  try {
    math::PolicyIterationOptions po;
    po.epsilon = c.learner.epsilon;
    po.max_iterations = std::max(50, c.learner.max_iterations);
    const math::PolicyIterationResult pi =
        math::policy_iteration(a, b, c.q, r_mat, res.k_initial, po);
    if (!pi.converged) {
      return Refusal{WindowLearningStatus::kModelBasedFailed,
                     "Algorithm 1 on the identified model did not converge in " +
                         std::to_string(pi.iterations) + " iterations"};
    }
    res.k_model = pi.k;
    res.p_model = pi.p;
    res.model_iterations = pi.iterations;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   std::string("Algorithm 1 on the identified model: ") + e.what()};
  }
  return std::nullopt;
}

// Step 3: Algorithm 2 on the window's states from the RTS smoother of the identified model;
// transitions whose interval is off t_s by more than max_interval_deviation are skipped.
StepResult learn_on_smoothed_states(const WindowData& d, const WindowLearningConfig& c,
                                    WindowLearningResult& res) {
  const double ts = c.nominal.sample_time_s;
  const model::LateralModel cont = model::continuous_lateral_model(res.ident.params);
  res.smoothed_states = rts_smooth(d, cont.a, cont.b, res.ident.x0, c.smoother_initial_std,
                                   process_noise(c), c.ident.sigma_fix_m, c.ident.sigma_gyro_radps);
  for (const TimedValue& u : d.u) {
    res.grid_times.push_back(u.t);
  }
  res.grid_times.push_back(d.t_end);
  using Learner = adp::StateFeedbackLearner<4, 1>;
  Learner::InputMatrix r1 = Learner::InputMatrix::Constant(c.r);
  try {
    Learner learner(c.q, r1, c.learner);
    for (std::size_t k = 0; k < d.u.size(); ++k) {
      const double dt = res.grid_times[k + 1] - res.grid_times[k];
      if (std::abs(dt - ts) > c.max_interval_deviation * ts) {
        ++res.skipped_transitions;
        continue;
      }
      learner.add_sample(res.smoothed_states[k], Learner::Input::Constant(d.u[k].value),
                         res.smoothed_states[k + 1]);
    }
    res.samples = learner.sample_count();
    const Learner::Result lr = learner.learn(res.k_initial);
    res.learner_iterations = lr.iterations;
    if (!lr.ok()) {
      return Refusal{WindowLearningStatus::kLearnerRefused,
                     std::string("Algorithm 2: ") + adp::to_string(lr.status) + ": " + lr.message};
    }
    if (!lr.converged) {
      return Refusal{WindowLearningStatus::kLearnerRefused, "Algorithm 2 did not converge in " +
                                                                std::to_string(lr.iterations) +
                                                                " policy evaluations"};
    }
    res.k = lr.k;
    res.p = lr.p;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kBadConfig, e.what()};
  }
  return std::nullopt;
}

// Step 4: the two gains agree, and the learned one closes the identified loop with margin.
StepResult check_agreement(const WindowLearningConfig& c, WindowLearningResult& res) {
  const Eigen::Matrix4d& a = res.identified.a;
  const Eigen::Vector4d& b = res.identified.b;
  res.relative_disagreement = (res.k - res.k_model).norm() / res.k_model.norm();
  res.rho_closed_loop = math::spectral_radius(a - b * res.k);
  if (!(res.relative_disagreement <= c.agreement_tolerance)) {
    return Refusal{WindowLearningStatus::kDisagree,
                   "Algorithm 2 and Algorithm 1 on the identified model differ by " +
                       number(res.relative_disagreement) + " (relative), more than " +
                       number(c.agreement_tolerance)};
  }
  if (!(res.rho_closed_loop <= c.max_closed_loop_rho)) {
    return Refusal{WindowLearningStatus::kClosedLoopMargin,
                   "rho(A_id - B_id K) = " + number(res.rho_closed_loop) + " exceeds " +
                       number(c.max_closed_loop_rho)};
  }
  return std::nullopt;
}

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
  try {
    math::PolicyIterationOptions po;
    po.epsilon = c.learner.epsilon;
    po.max_iterations = std::max(50, c.learner.max_iterations);
    const math::PolicyIterationResult pi = math::policy_iteration(
        zoh.a, zoh.b, q5, Eigen::Matrix<double, 1, 1>::Constant(c.r), k_start, po);
    if (!pi.converged) {
      return Refusal{WindowLearningStatus::kModelBasedFailed,
                     "Algorithm 1 on the identified model did not converge in " +
                         std::to_string(pi.iterations) + " iterations"};
    }
    res.k_servo_model = pi.k;
    res.model_iterations = pi.iterations;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   std::string("Algorithm 1 on the identified model: ") + e.what()};
  }
  // Step 3: Algorithm 2 on the smoother's z.
  const model::ServoLateralModel cont =
      model::continuous_servo_lateral_model(res.ident.params, tau);
  Eigen::Matrix<double, 5, 1> z0;
  z0 << res.ident.x0, res.ident.delta0_rad;
  const std::vector<Eigen::Matrix<double, 5, 1>> z =
      rts_smooth_n<5>(d, cont.a, cont.b, z0, c.smoother_initial_std, process_noise(c),
                      c.ident.sigma_fix_m, c.ident.sigma_gyro_radps);
  for (const TimedValue& u : d.u) {
    res.grid_times.push_back(u.t);
  }
  res.grid_times.push_back(d.t_end);
  for (const auto& zk : z) {
    res.smoothed_states.emplace_back(zk.head<4>());
  }
  const double ts = c.nominal.sample_time_s;
  using Learner = adp::StateFeedbackLearner<5, 1>;
  try {
    Learner learner(q5, Learner::InputMatrix::Constant(c.r), c.learner);
    for (std::size_t k = 0; k < d.u.size(); ++k) {
      const double dt = res.grid_times[k + 1] - res.grid_times[k];
      if (std::abs(dt - ts) > c.max_interval_deviation * ts) {
        ++res.skipped_transitions;
        continue;
      }
      learner.add_sample(z[k], Learner::Input::Constant(d.u[k].value), z[k + 1]);
    }
    res.samples = learner.sample_count();
    const Learner::Result lr = learner.learn(k_start);
    res.learner_iterations = lr.iterations;
    if (!lr.ok() || !lr.converged) {
      return Refusal{
          WindowLearningStatus::kLearnerRefused,
          !lr.ok() ? std::string("Algorithm 2: ") + adp::to_string(lr.status) + ": " + lr.message
                   : "Algorithm 2 did not converge in " + std::to_string(lr.iterations) +
                         " policy evaluations"};
    }
    res.k_servo = lr.k;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kBadConfig, e.what()};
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

}  // namespace

namespace {

bool fits_servo(const WindowLearningConfig& c) {
  return std::find(c.ident.fit.begin(), c.ident.fit.end(), FitParameter::kServoLag) !=
         c.ident.fit.end();
}

// Steps 1–4 on a prepared window.
WindowLearningResult learn_prepared(const WindowData& d, const WindowLearningConfig& c) {
  WindowLearningResult res;
  const auto refuse = [&res](WindowLearningStatus s, const std::string& why) {
    res.status = s;
    res.message = why;
    return res;
  };
  // 1. Output-error identification. With the servo's lag the gain's spread decides
  // identifiability (max_gain_spread), not each parameter's standard error.
  OutputErrorOptions ident_options = c.ident;
  if (fits_servo(c)) {
    ident_options.max_relative_stderr = std::numeric_limits<double>::infinity();
  }
  res.ident = fit_output_error(d, c.nominal, ident_options);
  if (!res.ident.ok()) {
    return refuse(WindowLearningStatus::kIdentificationRefused, res.ident.message);
  }
  res.identified = model::zoh_lateral_model(res.ident.params);  // at the window's mean speed
  if (res.ident.has_servo()) {
    if (StepResult r = learn_with_servo(d, c, res)) {
      return refuse(r->status, r->why);
    }
    res.status = WindowLearningStatus::kAccepted;
    res.message.clear();
    return res;
  }
  // 2.-4. The model-based cross-check, Algorithm 2 on smoothed states, the acceptance.
  if (StepResult r = model_based_gain(c, res)) {
    return refuse(r->status, r->why);
  }
  if (StepResult r = learn_on_smoothed_states(d, c, res)) {
    return refuse(r->status, r->why);
  }
  if (StepResult r = check_agreement(c, res)) {
    return refuse(r->status, r->why);
  }
  res.status = WindowLearningStatus::kAccepted;
  res.message.clear();
  return res;
}

}  // namespace

WindowLearningResult learn_from_window(const RawWindow& w, const WindowLearningConfig& c) {
  WindowLearningResult res;
  if (const std::string e = validate(c); !e.empty()) {
    res.status = WindowLearningStatus::kBadConfig;
    res.message = e;
    return res;
  }
  WindowData d;
  if (const std::string e = prepare_window(w, c.nominal.sample_time_s, &d); !e.empty()) {
    res.ident.status = IdentStatus::kBadWindow;
    res.ident.message = e;
    res.status = WindowLearningStatus::kIdentificationRefused;
    res.message = e;
    return res;
  }
  res = learn_prepared(d, c);
  // A refused fit whose τ went below a tenth of t_s (or to its lower bound): the servo is too
  // fast for this window to see — the fit crawls toward τ = 0, where the cost is flat — so the
  // model without it is the right one. (A lag that is seen but leaves the gain undetermined is
  // refused instead: the bin collects again.)
  bool tau_at_floor = false;
  for (const ParameterEstimate& e : res.ident.parameters) {
    tau_at_floor = tau_at_floor || (e.which == FitParameter::kServoLag &&
                                    (e.value < 0.1 * c.nominal.sample_time_s ||
                                     e.value <= e.initial / c.ident.bound_factor * (1.0 + 1e-6)));
  }
  if (fits_servo(c) && res.status == WindowLearningStatus::kIdentificationRefused && tau_at_floor) {
    WindowLearningConfig without = c;
    without.ident.fit.erase(
        std::remove(without.ident.fit.begin(), without.ident.fit.end(), FitParameter::kServoLag),
        without.ident.fit.end());
    if (!without.ident.fit.empty()) {
      const std::string why = res.message;
      res = learn_prepared(d, without);
      res.servo_dropped = why;
    }
  }
  return res;
}

}  // namespace adpilot::ident
