// Basis functions Φ_f, Φ_g, Φ_α, Φ_V of the report's §2.5.1.
#include "adpilot/follow/basis.hpp"

#include <cmath>

namespace adpilot::follow {

FeatureF phi_f(double speed_mps, double yaw_rate_radps) {
  const double v = guarded_speed(speed_mps);
  return FeatureF(yaw_rate_radps / v, yaw_rate_radps, yaw_rate_radps / (v * v));
}

FeatureG phi_g(double speed_mps) {
  return FeatureG(1.0, 1.0 / guarded_speed(speed_mps));
}

namespace {

// Writes Poly_m(e) for m = 1, 2, 3 into out starting at index `at`; returns the next index.
template <typename Out>
int poly1(const ErrorState& e, Out& out, int at) {
  for (int i = 0; i < 6; ++i)
    out(at++) = e(i);
  return at;
}
template <typename Out>
int poly2(const ErrorState& e, Out& out, int at) {
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j)
      out(at++) = e(i) * e(j);
  return at;
}
template <typename Out>
int poly3(const ErrorState& e, Out& out, int at) {
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j)
      for (int k = j; k < 6; ++k)
        out(at++) = e(i) * e(j) * e(k);
  return at;
}
// Poly_m(e) ⊗ CS1: each monomial times [1 − cos e3, sin e3], monomial-major (Kronecker order).
template <typename Out>
int times_cs1(const Out& src, int from, int to, double c1, double s1, Out& out, int at) {
  for (int i = from; i < to; ++i) {
    out(at++) = src(i) * c1;
    out(at++) = src(i) * s1;
  }
  return at;
}

}  // namespace

FeatureAlpha phi_alpha(const ErrorState& e, double leader_speed_mps) {
  FeatureAlpha out;
  const double v_f = guarded_speed(leader_speed_mps - e(3));
  const double c1 = 1.0 - std::cos(e(2)), s1 = std::sin(e(2));
  int at = poly2(e, out, 0);     // 0..20
  at = poly1(e, out, at);        // 21..26
  for (int i = 0; i < 6; ++i) {  // 27..38
    out(at++) = e(i) * c1;
    out(at++) = e(i) * s1;
  }
  for (int i = 3; i < 6; ++i)
    out(at++) = e(i) / v_f;  // 39..41
  out(at++) = 1.0;           // 42
  return out;
}

FeatureValue phi_value(const ErrorState& e, double leader_speed_mps) {
  FeatureValue out;
  const double v_f = guarded_speed(leader_speed_mps - e(3));
  const double c1 = 1.0 - std::cos(e(2)), s1 = std::sin(e(2));
  int at = poly3(e, out, 0);  // 0..55
  const int p2 = at;
  at = poly2(e, out, at);                             // 56..76
  at = times_cs1(out, p2, p2 + 21, c1, s1, out, at);  // 77..118
  const int p1 = at;
  at = poly1(e, out, at);                            // 119..124
  at = times_cs1(out, p1, p1 + 6, c1, s1, out, at);  // 125..136
  for (int i = 3; i < 6; ++i)
    out(at++) = e(i) / v_f;  // 137..139
  return out;
}

}  // namespace adpilot::follow
