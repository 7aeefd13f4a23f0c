// Helpers shared by the identification units (output_error_window.cpp, output_error.cpp,
// window_learning.cpp). Private to src/ident.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/ident/output_error.hpp"
#include "adpilot/math/expm.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::ident::detail {

// At most four physical parameters are fitted (OutputErrorOptions::fit: cf, cr, iz, tau): the
// fixed capacity of the fit's parameter vectors.
constexpr int kMaxParams = 4;

// The identification's state dimension N: 4 for eqs. (1)–(2), 5 with the steering servo
// (model::ServoLateralModel, δ the fifth state). These templates serve both.
template <int N>
using StateMatrix = Eigen::Matrix<double, N, N>;
template <int N>
using StateVector = Eigen::Matrix<double, N, 1>;

template <int N>
struct ContinuousModel {
  StateMatrix<N> a;
  StateVector<N> b;
};

// The candidate's continuous model: eq. (1) for N = 4 (tau unused), with the servo for N = 5.
template <int N>
ContinuousModel<N> continuous_model(const model::LateralParams& p, [[maybe_unused]] double tau_s) {
  static_assert(N == 4 || N == 5, "4 states, or 5 with the servo");
  if constexpr (N == 4) {
    const model::LateralModel m = model::continuous_lateral_model(p);
    return {m.a, m.b};
  } else {
    const model::ServoLateralModel m = model::continuous_servo_lateral_model(p, tau_s);
    return {m.a, m.b};
  }
}

// Exact ZOH transition over dt: exp([[Ac, Bc], [0, 0]]·dt) = [[Φ, Γ], [0, 1]].
template <int N>
struct TransitionN {
  StateMatrix<N> phi;
  StateVector<N> gamma;
};

template <int N>
using AugmentedMatrix = Eigen::Matrix<double, N + 1, N + 1>;

// [[Ac, Bc], [0, 0]], whose exponential over dt is the ZOH transition.
template <int N>
AugmentedMatrix<N> augmented(const StateMatrix<N>& ac, const StateVector<N>& bc) {
  AugmentedMatrix<N> m = AugmentedMatrix<N>::Zero();
  m.template topLeftCorner<N, N>() = ac;
  m.template topRightCorner<N, 1>() = bc;
  return m;
}

// Φ and Γ out of exp([[Ac, Bc], [0, 0]]·dt).
template <int N>
TransitionN<N> transition_of(const AugmentedMatrix<N>& e) {
  return {e.template topLeftCorner<N, N>(), e.template topRightCorner<N, 1>()};
}

template <int N>
TransitionN<N> zoh_transition_n(const StateMatrix<N>& ac, const StateVector<N>& bc, double dt) {
  return transition_of<N>(math::expm(AugmentedMatrix<N>(augmented<N>(ac, bc) * dt)));
}

// Whether `fit` holds parameter p.
inline bool fits(const std::vector<FitParameter>& fit, FitParameter p) {
  return std::find(fit.begin(), fit.end(), p) != fit.end();
}

// A number in refusal and summary texts: six significant digits.
inline std::string number(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

}  // namespace adpilot::ident::detail
