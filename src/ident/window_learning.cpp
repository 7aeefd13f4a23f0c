// The gain from one raw window: identified model → RTS smoother → Algorithm 2, cross-checked by
// Algorithm 1 on the identified model, with a closed-loop margin (ρ ≤ max_closed_loop_rho).
#include "adpilot/ident/window_learning.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "ident_detail.hpp"

namespace adpilot::ident {
namespace {

using detail::number;

// Gain of the Riccati difference equation iterated from P = Q until it settles (value
// iteration): a stabilising start for Hewer's iteration when K0 does not stabilise the identified
// model. Returns false when it does not settle.
bool riccati_gain(const Eigen::Matrix4d& a, const Eigen::Vector4d& b, const Eigen::Matrix4d& q,
                  double r, Eigen::RowVector4d* k) {
  Eigen::Matrix4d p = q;
  for (int i = 0; i < 100000; ++i) {
    const double s = r + b.dot(p * b);
    const Eigen::RowVector4d gain = (b.transpose() * p * a) / s;
    Eigen::Matrix4d next = q + a.transpose() * p * a - a.transpose() * p * b * gain;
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
  if (!(c.max_interval_deviation > 0.0 && c.max_interval_deviation < 1.0)) {
    return "max_interval_deviation = " + number(c.max_interval_deviation) + " is outside (0, 1)";
  }
  return {};
}

namespace {

// A node of the smoother: every distinct time of a u row, of t_end or of a measurement.
struct SmootherNode {
  double t = 0.0;
  int grid = -1;  // index into the grid (u rows, then t_end), or -1
  std::size_t meas_begin = 0, meas_end = 0;
  Eigen::Matrix4d phi = Eigen::Matrix4d::Identity();  // transition from the previous node
  Eigen::Vector4d x_pred = Eigen::Vector4d::Zero();
  Eigen::Matrix4d p_pred = Eigen::Matrix4d::Zero();
  Eigen::Vector4d x_filt = Eigen::Vector4d::Zero();
  Eigen::Matrix4d p_filt = Eigen::Matrix4d::Zero();
};

// The nodes in time order, from the grid (u rows and t_end) and the measurements.
std::vector<SmootherNode> smoother_nodes(const WindowData& d, const std::vector<double>& grid) {
  std::vector<SmootherNode> nodes;
  std::size_t ig = 0, im = 0;
  while (ig < grid.size() || im < d.measurements.size()) {
    const double tg = ig < grid.size() ? grid[ig] : std::numeric_limits<double>::infinity();
    const double tm =
        im < d.measurements.size() ? d.measurements[im].t : std::numeric_limits<double>::infinity();
    const double t = std::min(tg, tm);
    if (nodes.empty() || nodes.back().t != t) {
      SmootherNode n;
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
void measurement_update(const WindowData& d, SmootherNode& n, double sigma_fix_m,
                        double sigma_gyro_radps) {
  Eigen::Vector4d x = n.x_pred;
  Eigen::Matrix4d p = n.p_pred;
  for (std::size_t j = n.meas_begin; j < n.meas_end; ++j) {
    const Measurement& m = d.measurements[j];
    const int row = m.kind == Measurement::Kind::kFix ? 0 : 3;
    const double sigma = m.kind == Measurement::Kind::kFix ? sigma_fix_m : sigma_gyro_radps;
    const double s = p(row, row) + sigma * sigma;
    const Eigen::Vector4d gain = p.col(row) / s;
    x += gain * (m.value - x(row));
    // Joseph form keeps P symmetric and positive semi-definite.
    Eigen::Matrix4d ikh = Eigen::Matrix4d::Identity();
    ikh.col(row) -= gain;
    p = ikh * p * ikh.transpose() + gain * gain.transpose() * (sigma * sigma);
  }
  n.x_filt = x;
  n.p_filt = 0.5 * (p + p.transpose());
}

}  // namespace

std::vector<Eigen::Vector4d> rts_smooth(const WindowData& d, const Eigen::Matrix4d& ac,
                                        const Eigen::Vector4d& bc, const Eigen::Vector4d& x0,
                                        double initial_std, double process_noise,
                                        double sigma_fix_m, double sigma_gyro_radps) {
  std::vector<double> grid;
  for (const TimedValue& u : d.u) {
    grid.push_back(u.t);
  }
  grid.push_back(d.t_end);
  std::vector<SmootherNode> nodes = smoother_nodes(d, grid);

  // Forward Kalman filter.
  double u = d.u.front().value;
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    SmootherNode& n = nodes[k];
    if (k == 0) {
      n.x_pred = x0;
      n.p_pred = Eigen::Matrix4d::Identity() * (initial_std * initial_std);
    } else {
      const SmootherNode& prev = nodes[k - 1];
      const double dt = n.t - prev.t;
      const Transition tr = zoh_transition(ac, bc, dt);
      n.phi = tr.phi;
      n.x_pred = tr.phi * prev.x_filt + tr.gamma * u;
      n.p_pred = tr.phi * prev.p_filt * tr.phi.transpose() +
                 Eigen::Matrix4d::Identity() * (process_noise * dt);
    }
    if (n.grid >= 0 && n.grid < static_cast<int>(d.u.size())) {
      u = d.u[static_cast<std::size_t>(n.grid)].value;  // held from this node on
    }
    measurement_update(d, n, sigma_fix_m, sigma_gyro_radps);
  }

  // Backward RTS pass.
  std::vector<Eigen::Vector4d> smoothed(nodes.size());
  smoothed.back() = nodes.back().x_filt;
  for (std::size_t k = nodes.size() - 1; k-- > 0;) {
    const SmootherNode& n = nodes[k];
    const SmootherNode& next = nodes[k + 1];
    // C = P_f Φᵀ P_pred⁻¹, computed as (P_pred⁻¹ Φ P_f)ᵀ with P_pred symmetric.
    const Eigen::Matrix4d c = next.p_pred.ldlt().solve(next.phi * n.p_filt).transpose();
    smoothed[k] = n.x_filt + c * (smoothed[k + 1] - next.x_pred);
  }
  std::vector<Eigen::Vector4d> out(grid.size(), Eigen::Vector4d::Zero());
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    if (nodes[k].grid >= 0) {
      out[static_cast<std::size_t>(nodes[k].grid)] = smoothed[k];
    }
  }
  return out;
}

namespace {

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
  if (!res.k0_stabilises_identified && !riccati_gain(a, b, c.q, c.r, &res.k_initial)) {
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
  res.smoothed_states =
      rts_smooth(d, cont.a, cont.b, res.ident.x0, c.smoother_initial_std, c.smoother_process_noise,
                 c.ident.sigma_fix_m, c.ident.sigma_gyro_radps);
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

}  // namespace

WindowLearningResult learn_from_window(const RawWindow& w, const WindowLearningConfig& c) {
  WindowLearningResult res;
  const auto refuse = [&res](WindowLearningStatus s, const std::string& why) {
    res.status = s;
    res.message = why;
    return res;
  };
  if (const std::string e = validate(c); !e.empty()) {
    return refuse(WindowLearningStatus::kBadConfig, e);
  }
  WindowData d;
  if (const std::string e = prepare_window(w, c.nominal.sample_time_s, &d); !e.empty()) {
    res.ident.status = IdentStatus::kBadWindow;
    res.ident.message = e;
    return refuse(WindowLearningStatus::kIdentificationRefused, e);
  }
  // 1. Output-error identification.
  res.ident = fit_output_error(d, c.nominal, c.ident);
  if (!res.ident.ok()) {
    return refuse(WindowLearningStatus::kIdentificationRefused, res.ident.message);
  }
  res.identified = model::zoh_lateral_model(res.ident.params);  // at the window's mean speed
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

}  // namespace adpilot::ident
