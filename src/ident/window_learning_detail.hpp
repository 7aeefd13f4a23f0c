// Internals of the gain from a raw window shared by window_learning.cpp and
// window_learning_servo.cpp (4 states, and 5 with the steering servo's δ). Private to src/ident.
#pragma once

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/math/lqr.hpp"
#include "ident_detail.hpp"

namespace adpilot::ident::detail {

// Gain of the Riccati difference equation iterated from P = Q until it settles (value
// iteration): a stabilising start for Hewer's iteration when K0 does not stabilise the identified
// model. Returns false when it does not settle.
template <int N>
inline bool riccati_gain(const StateMatrix<N>& a, const StateVector<N>& b, const StateMatrix<N>& q,
                         double r, Eigen::Matrix<double, 1, N>* k) {
  StateMatrix<N> p = q;
  for (int i = 0; i < 100000; ++i) {
    const double s = r + b.dot(p * b);
    const Eigen::Matrix<double, 1, N> gain = (b.transpose() * p * a) / s;
    StateMatrix<N> next = q + a.transpose() * p * a - a.transpose() * p * b * gain;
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

// A node of the smoother: every distinct time of a u row, of t_end or of a measurement.
template <int N>
struct SmootherNode {
  using Mat = StateMatrix<N>;
  using Vec = StateVector<N>;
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
  using Mat = StateMatrix<N>;
  using Vec = StateVector<N>;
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
std::vector<StateVector<N>> rts_smooth_n(const WindowData& d, const StateMatrix<N>& ac,
                                         const StateVector<N>& bc, const StateVector<N>& x0,
                                         double initial_std, double process_noise,
                                         double sigma_fix_m, double sigma_gyro_radps) {
  using Mat = StateMatrix<N>;
  using Vec = StateVector<N>;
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
      const TransitionN<N> tr = zoh_transition_n<N>(ac, bc, dt);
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

// The smoother's absolute process noise intensity (units²/s) from the relative setting.
inline double process_noise(const WindowLearningConfig& c) {
  return c.smoother_process_noise * c.ident.sigma_fix_m * c.ident.sigma_fix_m /
         c.nominal.sample_time_s;
}

// Why a step refused; no value when it passed.
struct Refusal {
  WindowLearningStatus status;
  std::string why;
};
using StepResult = std::optional<Refusal>;

// Algorithm 2 (StateFeedbackLearner<N, 1>) on the window's smoothed states `z` at the grid
// (res.grid_times): transitions whose interval is off t_s by more than max_interval_deviation
// are skipped (the learner assumes one fixed t_s). Fills res.samples, skipped_transitions and
// learner_iterations; *k and *p get the learned gain and its P.
template <int N>
StepResult run_algorithm2(const WindowData& d, const WindowLearningConfig& c,
                          const Eigen::Matrix<double, N, N>& q,
                          const std::vector<Eigen::Matrix<double, N, 1>>& z,
                          const Eigen::Matrix<double, 1, N>& k_start, WindowLearningResult& res,
                          Eigen::Matrix<double, 1, N>* k, Eigen::Matrix<double, N, N>* p) {
  const double ts = c.nominal.sample_time_s;
  using Learner = adp::StateFeedbackLearner<N, 1>;
  try {
    Learner learner(q, Learner::InputMatrix::Constant(c.r), c.learner);
    for (std::size_t i = 0; i < d.u.size(); ++i) {
      const double dt = res.grid_times[i + 1] - res.grid_times[i];
      if (std::abs(dt - ts) > c.max_interval_deviation * ts) {
        ++res.skipped_transitions;
        continue;
      }
      learner.add_sample(z[i], Learner::Input::Constant(d.u[i].value), z[i + 1]);
    }
    res.samples = learner.sample_count();
    const typename Learner::Result lr = learner.learn(k_start);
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
    *k = lr.k;
    *p = lr.p;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kBadConfig, e.what()};
  }
  return std::nullopt;
}

// Algorithm 1 (math::policy_iteration, Hewer) on the identified model (a, b) from k_start:
// *k and *p get its gain and P, res.model_iterations its iterations.
inline StepResult run_algorithm1(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                 const Eigen::MatrixXd& q, const WindowLearningConfig& c,
                                 const Eigen::MatrixXd& k_start, WindowLearningResult& res,
                                 Eigen::MatrixXd* k, Eigen::MatrixXd* p) {
  try {
    math::PolicyIterationOptions po;
    po.epsilon = c.learner.epsilon;
    po.max_iterations = std::max(50, c.learner.max_iterations);
    const math::PolicyIterationResult pi =
        math::policy_iteration(a, b, q, Eigen::Matrix<double, 1, 1>::Constant(c.r), k_start, po);
    if (!pi.converged) {
      return Refusal{WindowLearningStatus::kModelBasedFailed,
                     "Algorithm 1 on the identified model did not converge in " +
                         std::to_string(pi.iterations) + " iterations"};
    }
    *k = pi.k;
    *p = pi.p;
    res.model_iterations = pi.iterations;
  } catch (const std::invalid_argument& e) {
    return Refusal{WindowLearningStatus::kModelBasedFailed,
                   std::string("Algorithm 1 on the identified model: ") + e.what()};
  }
  return std::nullopt;
}

// Steps 2–4 with the steering servo in the model (window_learning_servo.cpp).
StepResult learn_with_servo(const WindowData& d, const WindowLearningConfig& c,
                            WindowLearningResult& res);

}  // namespace adpilot::ident::detail
