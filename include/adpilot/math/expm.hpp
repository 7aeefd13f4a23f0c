// Matrix exponential for the ZOH discretisation of eqs. (1)–(2): exp([[Ac, Bc], [0, 0]]·t) holds
// Φ = e^{Ac t} and Γ = ∫₀ᵗ e^{Ac s} ds·Bc. One algorithm for every caller: the nominal model
// (dynamic size), the simulated plant and the identification (fixed 5×5, no heap allocation).
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace adpilot::math {

// Scaling and squaring of a Taylor series: scale so that ‖M/2^s‖₁ ≤ 0.25, sum 18 terms (the
// truncation error is below 0.25^19/19! ≈ 1e-28 relative, far under double precision), square s
// times. Accurate to ~1e-15 relative for the small, well-scaled matrices here (tested against
// Eigen's Padé-based MatrixExponential). Fixed-size arguments allocate nothing.
template <typename Derived>
typename Derived::PlainObject expm(const Eigen::MatrixBase<Derived>& m_in) {
  using Matrix = typename Derived::PlainObject;
  const Matrix m = m_in;
  const double norm = m.cwiseAbs().colwise().sum().maxCoeff();
  int s = 0;
  if (norm > 0.25) {
    s = static_cast<int>(std::ceil(std::log2(norm / 0.25)));
  }
  const Matrix x = m / std::ldexp(1.0, s);
  Matrix term = Matrix::Identity(m.rows(), m.cols());
  Matrix sum = term;
  for (int k = 1; k <= 18; ++k) {
    term = term * x / static_cast<double>(k);
    sum += term;
  }
  for (int i = 0; i < s; ++i) {
    sum = sum * sum;
  }
  return sum;
}

}  // namespace adpilot::math
