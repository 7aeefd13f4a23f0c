// Basis functions of the two learning phases (report §2.5.1): Φ_f, Φ_g of the feedforward
// model (53) and Φ_V, Φ_α of the value function and the feedback policy (68). Fixed sizes,
// allocation-free, RT-safe. Speeds pass through guarded_speed() before any division.
#pragma once

#include <Eigen/Core>

#include "adpilot/follow/geometry.hpp"

namespace adpilot::follow {

// Φ_f(v, ω) = [ω/v, ω, ω/v²] and Φ_g(v) = [1, 1/v].
constexpr int kFeatureF = 3;
constexpr int kFeatureG = 2;
using FeatureF = Eigen::Matrix<double, kFeatureF, 1>;
using FeatureG = Eigen::Matrix<double, kFeatureG, 1>;
FeatureF phi_f(double speed_mps, double yaw_rate_radps);
FeatureG phi_g(double speed_mps);

// Poly_m(e): every monomial of degree exactly m in e1..e6, in lexicographic index order
// (i ≤ j ≤ k): 6, 21 and 56 terms for m = 1, 2, 3. CS1 = [1 − cos e3, sin e3]; e456 = [e4, e5, e6]
// divided by v_L − e4 = v_F.
//
// Φ_α = [Poly2(e), Poly1(e), Poly1(e) ⊗ CS1, e456/(v_L − e4), 1]: 21 + 6 + 12 + 3 + 1 = 43.
// Φ_V = [Poly3(e), Poly2(e), Poly2(e) ⊗ CS1, Poly1(e), Poly1(e) ⊗ CS1, e456/(v_L − e4)]:
// 56 + 21 + 42 + 6 + 12 + 3 = 140. The report's Φ_V ends with a constant 1; it only enters (69)
// through Φ_V(t_{p+1}) − Φ_V(t_p) = 0, i.e. as a zero column of Θ_i, so it cannot be learned
// (V is defined up to a constant) and is left out.
constexpr int kFeatureAlpha = 43;
constexpr int kFeatureValue = 140;
using FeatureAlpha = Eigen::Matrix<double, kFeatureAlpha, 1>;
using FeatureValue = Eigen::Matrix<double, kFeatureValue, 1>;
FeatureAlpha phi_alpha(const ErrorState& e, double leader_speed_mps);
FeatureValue phi_value(const ErrorState& e, double leader_speed_mps);

}  // namespace adpilot::follow
