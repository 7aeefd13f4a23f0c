// Output-error identification, part 1: the window a fit works on (eqs. (1)–(2) sampled at the
// fixes and gyro readings), the ZOH transition of the continuous model, option checks and names.
// The fit itself is in output_error.cpp.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "adpilot/ident/output_error.hpp"
#include "adpilot/math/expm.hpp"
#include "ident_detail.hpp"

namespace adpilot::ident {
namespace {

using detail::kMaxParams;
using detail::number;

}  // namespace

const char* to_string(FitParameter p) {
  switch (p) {
    case FitParameter::kCornering:
      return "c";
    case FitParameter::kCorneringFront:
      return "cf";
    case FitParameter::kCorneringRear:
      return "cr";
    case FitParameter::kYawInertia:
      return "iz";
    case FitParameter::kServoLag:
      return "tau";
  }
  return "?";
}

std::string parse_fit_parameters(const std::string& text, std::vector<FitParameter>* out) {
  std::vector<FitParameter> fit;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= text.size(); ++i) {
    if (i != text.size() && text[i] != ',') {
      continue;
    }
    const std::string name = text.substr(start, i - start);
    start = i + 1;
    FitParameter p{};
    if (name == "c") {
      p = FitParameter::kCornering;
    } else if (name == "cf") {
      p = FitParameter::kCorneringFront;
    } else if (name == "cr") {
      p = FitParameter::kCorneringRear;
    } else if (name == "iz") {
      p = FitParameter::kYawInertia;
    } else if (name == "tau") {
      p = FitParameter::kServoLag;
    } else {
      return "unknown parameter '" + name + "' (allowed: c, cf, cr, iz, tau)";
    }
    if (detail::fits(fit, p)) {
      return "parameter '" + name + "' given twice";
    }
    fit.push_back(p);
  }
  if (detail::fits(fit, FitParameter::kCornering) &&
      (detail::fits(fit, FitParameter::kCorneringFront) ||
       detail::fits(fit, FitParameter::kCorneringRear))) {
    return "'c' (front = rear) cannot be combined with 'cf' or 'cr'";
  }
  *out = fit;
  return {};
}

std::string validate(const OutputErrorOptions& o) {
  std::vector<FitParameter> check;
  std::string names;
  for (FitParameter p : o.fit) {
    names += (names.empty() ? "" : ",") + std::string(to_string(p));
  }
  if (o.fit.empty()) {
    return "fit: at least one parameter (c, cf, cr, iz, tau) is needed";
  }
  if (o.fit.size() > static_cast<std::size_t>(kMaxParams)) {
    return "fit: at most 3 parameters";
  }
  if (const std::string e = parse_fit_parameters(names, &check); !e.empty()) {
    return "fit: " + e;
  }
  const auto bad = [](const char* name, double v, const char* range) {
    return std::string(name) + " = " + number(v) + " is outside " + range;
  };
  if (!(o.sigma_fix_m > 0.0 && o.sigma_fix_m <= 10.0)) {
    return bad("sigma_fix_m", o.sigma_fix_m, "(0, 10]");
  }
  if (!(o.sigma_gyro_radps > 0.0 && o.sigma_gyro_radps <= 10.0)) {
    return bad("sigma_gyro_radps", o.sigma_gyro_radps, "(0, 10]");
  }
  if (!(o.servo_time_constant_s >= 0.0 && o.servo_time_constant_s <= 1.0)) {
    return bad("servo_time_constant_s", o.servo_time_constant_s, "[0, 1]");
  }
  if (detail::fits(o.fit, FitParameter::kServoLag) && !(o.servo_time_constant_s > 0.0)) {
    return "fit: 'tau' needs servo_time_constant_s > 0 (where its fit starts)";
  }
  if (o.substeps < 1 || o.substeps > 1000) {
    return bad("substeps", o.substeps, "[1, 1000]");
  }
  if (o.max_iterations < 1 || o.max_iterations > 10000) {
    return bad("max_iterations", o.max_iterations, "[1, 10000]");
  }
  if (!(o.bound_factor > 1.0 && o.bound_factor <= 1e6)) {
    return bad("bound_factor", o.bound_factor, "(1, 1e6]");
  }
  if (!(o.step_tolerance > 0.0 && o.step_tolerance < 1.0)) {
    return bad("step_tolerance", o.step_tolerance, "(0, 1)");
  }
  if (!(o.max_relative_stderr > 0.0)) {
    return bad("max_relative_stderr", o.max_relative_stderr, "(0, inf)");
  }
  if (!(o.max_residual_sigmas > 0.0)) {
    return bad("max_residual_sigmas", o.max_residual_sigmas, "(0, inf)");
  }
  return {};
}

std::string prepare_window(const RawWindow& w, double sample_time_s, WindowData* out) {
  if (!(sample_time_s > 0.0) || !std::isfinite(sample_time_s)) {
    return "sample time t_s = " + number(sample_time_s) + " must be > 0";
  }
  WindowData d;
  for (const TimedValue& u : w.u) {
    if (!d.u.empty() && d.u.back().t == u.t) {
      d.u.back() = u;  // several u at one time: the last is what was held
    } else {
      d.u.push_back(u);
    }
  }
  if (d.u.size() < 2) {
    return "the window has " + std::to_string(d.u.size()) +
           " distinct u time(s); at least 2 are needed";
  }
  const double t_begin = d.u.front().t;
  d.t_end = d.u.back().t + sample_time_s;  // the last u row holds for one control period
  const auto inside = [&](double t) { return t >= t_begin && t <= d.t_end; };
  std::size_t iy = 0, ir = 0;
  // Merge fixes and gyro samples by time (each series is sorted: the file's t is non-decreasing).
  while (iy < w.y.size() || ir < w.r.size()) {
    const bool take_fix = ir >= w.r.size() || (iy < w.y.size() && w.y[iy].t <= w.r[ir].t);
    const TimedValue& tv = take_fix ? w.y[iy++] : w.r[ir++];
    if (!inside(tv.t)) {
      continue;
    }
    Measurement m;
    m.kind = take_fix ? Measurement::Kind::kFix : Measurement::Kind::kGyro;
    m.t = tv.t;
    m.value = tv.value;
    d.measurements.push_back(m);
    (take_fix ? d.fixes : d.gyro) += 1;
  }
  if (d.fixes == 0) {
    return "no position fix (y) lies inside the window [" + number(t_begin) + ", " +
           number(d.t_end) + "] s";
  }
  std::vector<double> speeds;
  for (const TimedValue& v : w.v) {
    if (inside(v.t)) {
      speeds.push_back(v.value);
    }
  }
  if (speeds.empty()) {
    for (const TimedValue& v : w.v) {
      speeds.push_back(v.value);
    }
  }
  if (speeds.empty()) {
    return "no speed (v) in the window: the model of eq. (1) needs V_x";
  }
  double sum = 0.0;
  for (double v : speeds) {
    sum += v;
  }
  d.speed_mps = sum / static_cast<double>(speeds.size());
  for (double v : speeds) {
    d.speed_spread_mps = std::max(d.speed_spread_mps, std::abs(v - d.speed_mps));
  }
  *out = std::move(d);
  return {};
}

Transition zoh_transition(const Eigen::Matrix4d& ac, const Eigen::Vector4d& bc, double dt) {
  const detail::TransitionN<4> t = detail::zoh_transition_n<4>(ac, bc, dt);
  return {t.phi, t.gamma};
}

const char* to_string(IdentStatus s) {
  switch (s) {
    case IdentStatus::kAccepted:
      return "accepted";
    case IdentStatus::kBadWindow:
      return "bad_window";
    case IdentStatus::kNotConverged:
      return "not_converged";
    case IdentStatus::kNotIdentifiable:
      return "not_identifiable";
    case IdentStatus::kModelDoesNotFit:
      return "model_does_not_fit";
  }
  return "?";
}

}  // namespace adpilot::ident
