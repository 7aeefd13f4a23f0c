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
#include "window_learning_detail.hpp"

namespace adpilot::ident {
namespace {

using detail::learn_with_servo;
using detail::learning_grid;
using detail::LearningGrid;
using detail::number;
using detail::process_noise;
using detail::Refusal;
using detail::riccati_gain;
using detail::rts_smooth_n;
using detail::run_algorithm1;
using detail::run_algorithm2;
using detail::StepResult;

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

std::vector<Eigen::Vector4d> rts_smooth(const WindowData& d, const Eigen::Matrix4d& ac,
                                        const Eigen::Vector4d& bc, const Eigen::Vector4d& x0,
                                        double initial_std, double process_noise,
                                        double sigma_fix_m, double sigma_gyro_radps) {
  std::vector<double> times;
  for (const TimedValue& u : d.u) {
    times.push_back(u.t);
  }
  times.push_back(d.t_end);
  return rts_smooth_n<4>(d, ac, bc, x0, initial_std, process_noise, sigma_fix_m, sigma_gyro_radps,
                         times);
}

namespace {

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
  Eigen::MatrixXd k, p;
  if (StepResult r = run_algorithm1(a, b, c.q, c, res.k_initial, res, &k, &p)) {
    return r;
  }
  res.k_model = k;
  res.p_model = p;
  return std::nullopt;
}

// Step 3: Algorithm 2 on the window's states from the RTS smoother of the identified model, on
// the u rows' times or, when the intervals are not t_s, resampled onto the control grid
// (learning_grid).
StepResult learn_on_smoothed_states(const WindowData& d, const WindowLearningConfig& c,
                                    WindowLearningResult& res) {
  const model::LateralModel cont = model::continuous_lateral_model(res.ident.params);
  const LearningGrid g = learning_grid(d, c.nominal.sample_time_s, c.max_interval_deviation);
  res.smoothed_states =
      rts_smooth_n<4>(d, cont.a, cont.b, res.ident.x0, c.smoother_initial_std, process_noise(c),
                      c.ident.sigma_fix_m, c.ident.sigma_gyro_radps, g.times);
  return run_algorithm2<4>(g, c, c.q, res.smoothed_states, res.k_initial, res, &res.k, &res.p);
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

namespace {

bool fits_servo(const WindowLearningConfig& c) {
  return detail::fits(c.ident.fit, FitParameter::kServoLag);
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
