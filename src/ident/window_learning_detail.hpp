// Internals of the gain from a raw window shared by window_learning.cpp and
// window_learning_servo.cpp (4 states, and 5 with the steering servo's δ). Private to src/ident.
#pragma once

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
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

// The transitions Algorithm 2 learns from: z at t, the steering u held over [t, t + t_s], z at
// t + t_s (each exactly x_{k+1} = A x_k + B u_k of eq. (5) with the ZOH at t_s).
//  - A window recorded on the grid (every interval between u rows within max_interval_deviation
//    of t_s): one transition per u row, to the next u row (resampled = false).
//  - Otherwise — a fix-synchronous window (runtime.tick_sync: fix: ticks right after a fix, held
//    P or 2P of the fix period, e.g. 62.5 and 125 ms at 12 Hz with a 16 Hz stream), or missed
//    ticks: one transition of exactly t_s from each u row whose u is held at least t_s, none
//    from the shorter holds (within them u changes before t_s has passed, and a mean of the two
//    inputs is not the ZOH input of any interval: Algorithm 2 refused such data as inconsistent).
//    The smoother still switches u exactly at every u row, so z(t) and z(t + t_s) are the
//    identified model's states at those times.
struct LearningGrid {
  struct Transition {
    std::size_t from = 0, to = 0;  // indices into times
    double u = 0.0;
  };
  std::vector<double> times;  // the smoother's output times, increasing
  std::vector<Transition> transitions;
  bool resampled = false;
};

inline LearningGrid learning_grid(const WindowData& d, double ts, double max_deviation) {
  LearningGrid g;
  // How long u row i is held: to the next row, the last one to t_end.
  const auto hold = [&d](std::size_t i) {
    return (i + 1 < d.u.size() ? d.u[i + 1].t : d.t_end) - d.u[i].t;
  };
  bool regular = true;
  for (std::size_t i = 0; i < d.u.size(); ++i) {
    regular = regular && std::abs(hold(i) - ts) <= max_deviation * ts;
  }
  if (regular) {
    for (std::size_t i = 0; i < d.u.size(); ++i) {
      g.times.push_back(d.u[i].t);
      g.transitions.push_back({i, i + 1, d.u[i].value});
    }
    g.times.push_back(d.t_end);
    return g;
  }
  g.resampled = true;
  for (std::size_t i = 0; i < d.u.size(); ++i) {
    if (hold(i) >= ts * (1.0 - 1e-9)) {
      g.times.push_back(d.u[i].t);
      g.times.push_back(d.u[i].t + ts);
      g.transitions.push_back({g.times.size() - 2, g.times.size() - 1, d.u[i].value});
    }
  }
  return g;
}

// A node of the smoother: every distinct time of a u row, of an output time (the learning
// grid), of t_end or of a measurement.
template <int N>
struct SmootherNode {
  using Mat = StateMatrix<N>;
  using Vec = StateVector<N>;
  double t = 0.0;
  int grid = -1;  // the u row that is held from here (index into d.u), or -1
  int out = -1;   // index into the output times, or -1
  std::size_t meas_begin = 0, meas_end = 0;
  Mat phi = Mat::Identity();  // transition from the previous node
  Vec x_pred = Vec::Zero();
  Mat p_pred = Mat::Zero();
  Vec x_filt = Vec::Zero();
  Mat p_filt = Mat::Zero();
};

// The nodes in time order, from the u rows, the output times and the measurements.
template <int N>
std::vector<SmootherNode<N>> smoother_nodes(const WindowData& d, const std::vector<double>& out) {
  constexpr double kNever = std::numeric_limits<double>::infinity();
  std::vector<SmootherNode<N>> nodes;
  nodes.reserve(d.u.size() + out.size() + d.measurements.size());
  std::size_t iu = 0, io = 0, im = 0;
  while (iu < d.u.size() || io < out.size() || im < d.measurements.size()) {
    const double tu = iu < d.u.size() ? d.u[iu].t : kNever;
    const double to = io < out.size() ? out[io] : kNever;
    const double tm = im < d.measurements.size() ? d.measurements[im].t : kNever;
    const double t = std::min({tu, to, tm});
    if (nodes.empty() || nodes.back().t != t) {
      SmootherNode<N> n;
      n.t = t;
      n.meas_begin = n.meas_end = im;
      nodes.push_back(n);
    }
    if (tu == t) {
      nodes.back().grid = static_cast<int>(iu++);
    } else if (to == t) {
      nodes.back().out = static_cast<int>(io++);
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

// The smoother of rts_smooth() for N states (4, or 5 with the servo's δ), its smoothed states
// at the times `out` (sorted, within [u.front().t, t_end]).
template <int N>
std::vector<StateVector<N>> rts_smooth_n(const WindowData& d, const StateMatrix<N>& ac,
                                         const StateVector<N>& bc, const StateVector<N>& x0,
                                         double initial_std, double process_noise,
                                         double sigma_fix_m, double sigma_gyro_radps,
                                         const std::vector<double>& out_times) {
  using Mat = StateMatrix<N>;
  using Vec = StateVector<N>;
  std::vector<SmootherNode<N>> nodes = smoother_nodes<N>(d, out_times);

  // Forward Kalman filter. The intervals between events repeat (a third are distinct in a
  // 100-sample window): each one's exact ZOH transition is computed once, from one Taylor series
  // of [[Ac, Bc], [0, 0]] (math::ExpmSeries).
  const math::ExpmSeries<AugmentedMatrix<N>> series(augmented<N>(ac, bc));
  std::map<double, TransitionN<N>> transitions;
  double u = d.u.front().value;
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    SmootherNode<N>& n = nodes[k];
    if (k == 0) {
      n.x_pred = x0;
      n.p_pred = Mat::Identity() * (initial_std * initial_std);
    } else {
      const SmootherNode<N>& prev = nodes[k - 1];
      const double dt = n.t - prev.t;
      auto it = transitions.find(dt);
      if (it == transitions.end()) {
        it = transitions.emplace(dt, transition_of<N>(series.at(dt))).first;
      }
      const TransitionN<N>& tr = it->second;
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
  std::vector<Vec> out(out_times.size(), Vec::Zero());
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    if (nodes[k].out >= 0) {
      out[static_cast<std::size_t>(nodes[k].out)] = smoothed[k];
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

// Algorithm 2 (StateFeedbackLearner<N, 1>) on the window's smoothed states `z` at the learning
// grid's times, one sample per transition of `g` (learning_grid()). Fills
// res.samples, grid_times, resampled and learner_iterations; *k and *p get the learned
// gain and its P.
template <int N>
StepResult run_algorithm2(const LearningGrid& g, const WindowLearningConfig& c,
                          const Eigen::Matrix<double, N, N>& q,
                          const std::vector<Eigen::Matrix<double, N, 1>>& z,
                          const Eigen::Matrix<double, 1, N>& k_start, WindowLearningResult& res,
                          Eigen::Matrix<double, 1, N>* k, Eigen::Matrix<double, N, N>* p) {
  using Learner = adp::StateFeedbackLearner<N, 1>;
  try {
    Learner learner(q, Learner::InputMatrix::Constant(c.r), c.learner);
    res.grid_times = g.times;
    res.resampled = g.resampled;
    for (const LearningGrid::Transition& tr : g.transitions) {
      learner.add_sample(z[tr.from], Learner::Input::Constant(tr.u), z[tr.to]);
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
