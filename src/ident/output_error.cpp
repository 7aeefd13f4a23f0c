// Output-error identification of eqs. (1)–(2) by bounded Levenberg–Marquardt with variable
// projection of the initial state (see the header for the method). The window it fits and the ZOH
// transition are in output_error_window.cpp.
#include "adpilot/ident/output_error.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>

#include "ident_detail.hpp"

namespace adpilot::ident {
namespace {

using detail::number;

using detail::kMaxParams;
using detail::StateMatrix;
using detail::StateVector;
using ParamVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxParams, 1>;
using ParamMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxParams, kMaxParams>;

bool fits_servo(const std::vector<FitParameter>& fit) {
  return detail::fits(fit, FitParameter::kServoLag);
}

double initial_value(FitParameter p, const model::LateralParams& n, const OutputErrorOptions& o) {
  switch (p) {
    case FitParameter::kCornering:
      return 0.5 * (n.cornering_front_n_per_rad + n.cornering_rear_n_per_rad);
    case FitParameter::kCorneringFront:
      return n.cornering_front_n_per_rad;
    case FitParameter::kCorneringRear:
      return n.cornering_rear_n_per_rad;
    case FitParameter::kYawInertia:
      return n.yaw_inertia_kgm2;
    case FitParameter::kServoLag:
      return o.servo_time_constant_s;
  }
  return 0.0;
}

// The candidate θ: the car's parameters and, with "tau", the servo's time constant.
struct Candidate {
  model::LateralParams params;
  double tau_s = 0.0;
};

Candidate apply(const std::vector<FitParameter>& fit, const ParamVector& log_theta,
                const model::LateralParams& nominal, const OutputErrorOptions& o) {
  Candidate c{nominal, o.servo_time_constant_s};
  std::vector<double> values(fit.size());
  for (std::size_t i = 0; i < fit.size(); ++i) {
    values[i] = std::exp(log_theta(static_cast<Eigen::Index>(i)));
  }
  set_parameters(fit, values, &c.params, &c.tau_s);
  return c;
}

// Predictions ŷ = G·z0 + f of every measurement for the continuous model (ac, bc) of N states:
// the ZOH simulation from u on the substep grid, with an exact partial step from the grid point
// before each measurement to its own time.
template <int N>
void simulate(const WindowData& d, const StateMatrix<N>& ac, const StateVector<N>& bc,
              double sample_time_s, int substeps, Eigen::MatrixXd* g, Eigen::VectorXd* f) {
  using Sens = Eigen::Matrix<double, N, N + 1>;  // state = Sens·[z0; 1]
  const std::size_t n_meas = d.measurements.size();
  g->resize(static_cast<Eigen::Index>(n_meas), N);
  f->resize(static_cast<Eigen::Index>(n_meas));
  Sens s = Sens::Zero();
  s.template leftCols<N>().setIdentity();
  std::size_t m = 0;
  double cached_h = -1.0;
  detail::TransitionN<N> step{};
  // exp([[Ac, Bc], [0, 0]]·t) as one Taylor series per simulation: a Horner sum for each
  // substep length h, and only the measured row (x1 or x4) for each partial step δ.
  const math::ExpmSeries<detail::AugmentedMatrix<N>> series(detail::augmented<N>(ac, bc));
  for (std::size_t i = 0; i < d.u.size(); ++i) {
    const double t0 = d.u[i].t;
    const bool last_interval = i + 1 == d.u.size();
    const double t1 = last_interval ? d.t_end : d.u[i + 1].t;
    const double u = d.u[i].value;
    const double duration = t1 - t0;
    const int n = std::max(1, static_cast<int>(std::lround(duration * substeps / sample_time_s)));
    const double h = duration / n;
    if (h != cached_h) {
      step = detail::transition_of<N>(series.at(h));
      cached_h = h;
    }
    for (int j = 0; j < n; ++j) {
      const double tg = t0 + j * h;
      const double tnext = j + 1 == n ? t1 : t0 + (j + 1) * h;
      const bool last = last_interval && j + 1 == n;
      while (m < n_meas &&
             (d.measurements[m].t < tnext || (last && d.measurements[m].t <= tnext))) {
        const Measurement& meas = d.measurements[m];
        const double delta = meas.t - tg;
        const int row = meas.kind == Measurement::Kind::kFix ? 0 : 3;  // y = x1, r = x4
        Eigen::Matrix<double, 1, N + 1> out = s.row(row);
        if (delta > 0.0) {
          // Only the measured row of the partial step: [Φ_row, Γ_row] applied to s (and u).
          const Eigen::Matrix<double, 1, N + 1> w = series.row_at(row, delta);
          out = w.template head<N>() * s;
          out(N) += w(N) * u;
        }
        g->row(static_cast<Eigen::Index>(m)) = out.template head<N>();
        (*f)(static_cast<Eigen::Index>(m)) = out(N);
        ++m;
      }
      Sens next = step.phi * s;
      next.col(N) += step.gamma * u;
      s = next;
    }
  }
}

// One evaluation of the variable-projection residual: weighted residuals with z0 eliminated.
template <int N>
struct Evaluation {
  Eigen::VectorXd e;  // weighted residuals
  StateVector<N> x0 = StateVector<N>::Zero();
  double cost = std::numeric_limits<double>::infinity();  // ‖e‖²
  bool finite = false;
};

template <int N>
class Problem {
 public:
  static constexpr int kStates = N;

  Problem(const WindowData& d, const model::LateralParams& nominal, const OutputErrorOptions& o)
      : d_(d), nominal_(nominal), o_(o) {
    const auto n = static_cast<Eigen::Index>(d.measurements.size());
    z_.resize(n);
    w_.resize(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const Measurement& m = d.measurements[static_cast<std::size_t>(i)];
      w_(i) = 1.0 / (m.kind == Measurement::Kind::kFix ? o.sigma_fix_m : o.sigma_gyro_radps);
      z_(i) = m.value * w_(i);
    }
  }

  Evaluation<N> evaluate(const ParamVector& log_theta) const {
    Evaluation<N> ev;
    const Candidate cand = apply(o_.fit, log_theta, nominal_, o_);
    const detail::ContinuousModel<N> c = detail::continuous_model<N>(cand.params, cand.tau_s);
    Eigen::MatrixXd g;
    Eigen::VectorXd f;
    simulate<N>(d_, c.a, c.b, nominal_.sample_time_s, o_.substeps, &g, &f);
    g = w_.asDiagonal() * g;
    const Eigen::VectorXd rhs = z_ - w_.cwiseProduct(f);
    // Columns scaled before the QR: x1's and x4's sensitivities differ by orders of magnitude.
    StateVector<N> scale = g.colwise().norm().transpose();
    for (int k = 0; k < N; ++k) {
      scale(k) = scale(k) > 0.0 ? scale(k) : 1.0;
    }
    const Eigen::MatrixXd gs = g * scale.cwiseInverse().asDiagonal();
    const StateVector<N> xs = gs.colPivHouseholderQr().solve(rhs);
    ev.x0 = xs.cwiseQuotient(scale);
    ev.e = rhs - g * ev.x0;
    ev.cost = ev.e.squaredNorm();
    ev.finite = std::isfinite(ev.cost) && ev.x0.allFinite();
    return ev;
  }

  // Forward-difference Jacobian of the projected residual with respect to log θ, from the
  // evaluation `at` of log_theta: one simulation per parameter (central differences took two;
  // the 1e-6 relative step's O(step) error in J moves the optimum by ~1e-6 of its standard error
  // — J only steers the steps, and the standard errors need it to a few digits).
  bool jacobian(const ParamVector& log_theta, const Evaluation<N>& at, Eigen::MatrixXd* jac) const {
    const auto p = log_theta.size();
    jac->resize(static_cast<Eigen::Index>(d_.measurements.size()), p);
    constexpr double kStep = 1e-6;  // relative change of θ
    for (Eigen::Index i = 0; i < p; ++i) {
      ParamVector plus = log_theta;
      plus(i) += kStep;
      const Evaluation<N> ep = evaluate(plus);
      if (!ep.finite) {
        return false;
      }
      jac->col(i) = (ep.e - at.e) / kStep;
    }
    return jac->allFinite();
  }

  const Eigen::VectorXd& weights() const { return w_; }

 private:
  const WindowData& d_;
  model::LateralParams nominal_;
  const OutputErrorOptions& o_;
  Eigen::VectorXd z_;  // weighted measurements
  Eigen::VectorXd w_;  // 1/σ per measurement
};

}  // namespace

void set_parameters(const std::vector<FitParameter>& fit, const std::vector<double>& values,
                    model::LateralParams* base, double* tau_s) {
  model::LateralParams& p = *base;
  for (std::size_t i = 0; i < fit.size() && i < values.size(); ++i) {
    const double v = values[i];
    switch (fit[i]) {
      case FitParameter::kCornering:
        p.cornering_front_n_per_rad = v;
        p.cornering_rear_n_per_rad = v;
        break;
      case FitParameter::kCorneringFront:
        p.cornering_front_n_per_rad = v;
        break;
      case FitParameter::kCorneringRear:
        p.cornering_rear_n_per_rad = v;
        break;
      case FitParameter::kYawInertia:
        p.yaw_inertia_kgm2 = v;
        break;
      case FitParameter::kServoLag:
        *tau_s = v;
        break;
    }
  }
}

OutputErrorResult fit_output_error(const RawWindow& w, const model::LateralParams& nominal,
                                   const OutputErrorOptions& options) {
  WindowData d;
  if (const std::string e = prepare_window(w, nominal.sample_time_s, &d); !e.empty()) {
    OutputErrorResult r;
    r.params = nominal;
    r.status = IdentStatus::kBadWindow;
    r.message = e;
    return r;
  }
  return fit_output_error(d, nominal, options);
}

namespace {

// Levenberg–Marquardt (Marquardt's diagonal scaling) with steps projected onto the box [lo, hi]
// of the log-parameters. Updates phi and current; false when a Jacobian is not finite.
template <int N>
bool levenberg_marquardt(const Problem<N>& problem, const OutputErrorOptions& o,
                         const ParamVector& lo, const ParamVector& hi, ParamVector& phi,
                         Evaluation<N>& current, int& it, bool& converged, std::string& error) {
  const int p = static_cast<int>(phi.size());
  Eigen::MatrixXd jac;
  double lambda = 1e-3;
  it = 0;
  for (; it < o.max_iterations && !converged; ++it) {
    if (!problem.jacobian(phi, current, &jac)) {
      error = "non-finite Jacobian at iteration " + std::to_string(it + 1);
      return false;
    }
    const ParamMatrix h = jac.transpose() * jac;
    const ParamVector grad = jac.transpose() * current.e;
    bool improved = false;
    while (lambda < 1e12) {
      ParamMatrix damped = h;
      for (int i = 0; i < p; ++i) {
        damped(i, i) += lambda * std::max(h(i, i), 1e-12);
      }
      const ParamVector step = damped.ldlt().solve(-grad);
      ParamVector trial = phi + step;
      trial = trial.cwiseMax(lo).cwiseMin(hi);
      const Evaluation<N> ev = problem.evaluate(trial);
      if (ev.finite && ev.cost <= current.cost) {
        const double moved = (trial - phi).cwiseAbs().maxCoeff();
        const double decrease = current.cost - ev.cost;
        phi = trial;
        current = ev;
        lambda = std::max(lambda / 3.0, 1e-12);
        improved = true;
        if (moved < o.step_tolerance || decrease <= 1e-14 * current.cost) {
          converged = true;
        }
        break;
      }
      lambda *= 4.0;
    }
    if (!improved) {
      // No step of any length lowers the cost: a minimum to the precision of the evaluation.
      converged = true;
    }
  }
  return true;
}

// The residuals' RMS in physical units, and s² of the weighted residuals.
template <int N>
void residual_statistics(const WindowData& d, const Problem<N>& problem,
                         const Evaluation<N>& current, int p, OutputErrorResult& r) {
  const int n = static_cast<int>(d.measurements.size());
  double sy = 0.0, sr = 0.0;
  for (int i = 0; i < n; ++i) {
    const Measurement& m = d.measurements[static_cast<std::size_t>(i)];
    const double e = current.e(i) / problem.weights()(i);
    (m.kind == Measurement::Kind::kFix ? sy : sr) += e * e;
  }
  r.rms_y_m = std::sqrt(sy / std::max(1, d.fixes));
  r.rms_r_radps = d.gyro > 0 ? std::sqrt(sr / d.gyro) : 0.0;
  r.residual_variance = current.cost / static_cast<double>(n - p - N);
}

// What the Gauss–Newton Hessian at the optimum says of each parameter: its standard error,
// whether it is weakly determined (above max_relative_stderr) or on the box.
struct ParameterQuality {
  bool singular = false;
  bool at_bound = false;
  std::string bound_names;  // the parameters on the box, "C_f = …, …"
  std::string weak;         // the weakly determined ones with their errors
};

ParameterQuality standard_errors(const Eigen::MatrixXd& jac, const ParamVector& phi,
                                 const ParamVector& lo, const ParamVector& hi,
                                 const model::LateralParams& nominal, const OutputErrorOptions& o,
                                 OutputErrorResult& r) {
  const int p = static_cast<int>(phi.size());
  ParameterQuality q;
  const ParamMatrix h = jac.transpose() * jac;
  const Eigen::SelfAdjointEigenSolver<ParamMatrix> eig(h);
  const double emax = eig.eigenvalues().maxCoeff();
  const double emin = eig.eigenvalues().minCoeff();
  q.singular = !(emin > 1e-14 * emax) || !(emax > 0.0);
  ParamMatrix cov = ParamMatrix::Zero(p, p);
  if (!q.singular) {
    cov = r.residual_variance * h.ldlt().solve(ParamMatrix::Identity(p, p));
    r.log_covariance = cov;
  }
  for (int i = 0; i < p; ++i) {
    ParameterEstimate est;
    est.which = o.fit[static_cast<std::size_t>(i)];
    est.initial = initial_value(est.which, nominal, o);
    est.value = std::exp(phi(i));
    const double rel = q.singular ? std::numeric_limits<double>::infinity() : std::sqrt(cov(i, i));
    est.std_error = rel * est.value;
    r.parameters.push_back(est);
    if (!(rel <= o.max_relative_stderr)) {
      q.weak += (q.weak.empty() ? "" : ", ") + std::string(to_string(est.which)) + " = " +
                number(est.value) + " ± " + number(est.std_error) + " (" + number(100.0 * rel) +
                " %)";
    }
    if (phi(i) <= lo(i) + 1e-9 || phi(i) >= hi(i) - 1e-9) {
      q.at_bound = true;
      q.bound_names += (q.bound_names.empty() ? "" : ", ") + std::string(to_string(est.which)) +
                       " = " + number(est.value);
    }
  }
  return q;
}

// Why the fit is refused, in this order: a singular Hessian means nothing can be said;
// residuals above the limit mean the model does not describe the data (the standard errors,
// scaled by a misfit s², would be inflated too and wrongly read "not identifiable"); then
// identifiability (a flat cost is also why Levenberg–Marquardt crawls, so it comes before the
// iteration limit); last, an optimum on the box. Empty when it is accepted.
std::string refusal(const OutputErrorResult& r, const ParameterQuality& q, bool converged,
                    const OutputErrorOptions& o, IdentStatus* status) {
  const bool singular = q.singular;
  const bool at_bound = q.at_bound;
  const std::string& bound_names = q.bound_names;
  const std::string& weak = q.weak;
  const bool fits = r.rms_y_m <= o.max_residual_sigmas * o.sigma_fix_m &&
                    r.rms_r_radps <= o.max_residual_sigmas * o.sigma_gyro_radps;
  const std::string residual_text = "RMS residuals y " + number(r.rms_y_m) + " m (σ_fix " +
                                    number(o.sigma_fix_m) + "), r " + number(r.rms_r_radps) +
                                    " rad/s (σ_gyro " + number(o.sigma_gyro_radps) + ")";
  if (singular) {
    *status = IdentStatus::kNotIdentifiable;
    return "the Gauss-Newton Hessian is singular: the data do not determine the parameters";
  }
  if (!fits) {
    *status = IdentStatus::kModelDoesNotFit;
    return residual_text + " exceed " + number(o.max_residual_sigmas) + " σ" +
           (at_bound ? " (at the parameter bound " + bound_names + ")" : "") +
           (converged ? "" : " (the fit did not converge)");
  }
  if (!weak.empty()) {
    *status = IdentStatus::kNotIdentifiable;
    return "relative standard error above " + number(100.0 * o.max_relative_stderr) + " %: " + weak;
  }
  if (!converged) {
    *status = IdentStatus::kNotConverged;
    return "not converged in " + std::to_string(o.max_iterations) + " iterations";
  }
  if (at_bound) {
    *status = IdentStatus::kNotConverged;
    return "the optimum lies on the parameter bound (" + bound_names +
           "; bounds are the configured value ×/÷ " + number(o.bound_factor) + ")";
  }
  return {};
}

}  // namespace

namespace {

// The fit with N states (4, or 5 with the servo), from the checks on.
template <int N>
OutputErrorResult fit_n(const WindowData& d, const model::LateralParams& nominal,
                        const OutputErrorOptions& o, OutputErrorResult r) {
  const auto refuse = [&r](IdentStatus s, const std::string& why) {
    r.status = s;
    r.message = why;
    return r;
  };
  const int p = static_cast<int>(o.fit.size());
  const int n = static_cast<int>(d.measurements.size());
  if (n <= p + N) {
    return refuse(IdentStatus::kBadWindow, std::to_string(n) + " measurements for " +
                                               std::to_string(p + N) +
                                               " unknowns (parameters and the initial state)");
  }
  r.fixes_used = d.fixes;
  r.gyro_used = d.gyro;

  ParamVector phi(p), lo(p), hi(p);
  for (int i = 0; i < p; ++i) {
    const double init = initial_value(o.fit[static_cast<std::size_t>(i)], nominal, o);
    phi(i) = std::log(init);
    lo(i) = phi(i) - std::log(o.bound_factor);
    hi(i) = phi(i) + std::log(o.bound_factor);
  }
  const Problem<N> problem(d, nominal, o);
  Evaluation<N> current = problem.evaluate(phi);
  if (!current.finite) {
    return refuse(IdentStatus::kNotConverged,
                  "the simulation at the initial parameters is not finite");
  }

  int it = 0;
  bool converged = false;
  std::string lm_error;
  if (!levenberg_marquardt(problem, o, lo, hi, phi, current, it, converged, lm_error)) {
    return refuse(IdentStatus::kNotConverged, lm_error);
  }
  r.iterations = it;
  r.x0 = current.x0.template head<4>();
  const Candidate cand = apply(o.fit, phi, nominal, o);
  r.params = cand.params;
  if constexpr (N == 5) {
    r.servo_time_constant_s = cand.tau_s;
    r.delta0_rad = current.x0(4);
  }
  residual_statistics(d, problem, current, p, r);
  // Standard errors from the Gauss–Newton Hessian at the optimum.
  Eigen::MatrixXd jac;
  if (!problem.jacobian(phi, current, &jac)) {
    return refuse(IdentStatus::kNotConverged, "non-finite Jacobian at the optimum");
  }
  const ParameterQuality q = standard_errors(jac, phi, lo, hi, nominal, o, r);
  r.converged = converged && !q.at_bound;
  if (const std::string why = refusal(r, q, converged, o, &r.status); !why.empty()) {
    r.message = why;
    return r;
  }
  r.status = IdentStatus::kAccepted;
  r.message.clear();
  return r;
}

}  // namespace

OutputErrorResult fit_output_error(const WindowData& d, const model::LateralParams& nominal_in,
                                   const OutputErrorOptions& o) {
  OutputErrorResult r;
  model::LateralParams nominal = nominal_in;
  nominal.speed_mps = d.speed_mps;
  r.params = nominal;
  if (const std::string e = validate(o); !e.empty()) {
    r.status = IdentStatus::kBadWindow;
    r.message = "options: " + e;
    return r;
  }
  if (const std::string e = model::validate(nominal); !e.empty()) {
    r.status = IdentStatus::kBadWindow;
    r.message = "model: " + e;
    return r;
  }
  return fits_servo(o.fit) || o.servo_time_constant_s > 0.0 ? fit_n<5>(d, nominal, o, r)
                                                            : fit_n<4>(d, nominal, o, r);
}

}  // namespace adpilot::ident
