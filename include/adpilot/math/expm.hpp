// Matrix exponential for the ZOH discretisation of eqs. (1)–(2): exp([[Ac, Bc], [0, 0]]·t) holds
// Φ = e^{Ac t} and Γ = ∫₀ᵗ e^{Ac s} ds·Bc. One algorithm for every caller: the nominal model
// (dynamic size), the simulated plant and the identification (fixed 5×5, no heap allocation).
#pragma once

#include <Eigen/Core>
#include <array>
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

// exp(M·t), or one row of it, for many t with one M: the Taylor coefficients M^k / k!
// (k = 0..kTerms−1) are computed once, and each t is a Horner sum Σ (M^k/k!)·t^k — of n×n
// matrices for at(), of one row's n-vectors for row_at() — over the terms that matter: up to
// the first k with ‖M·t‖₁^k / k! below 1e-18 (at most kTerms; at ‖M·t‖₁ = 1 the first term
// left out is below 1/kTerms! ≈ 9e-22). Used while ‖M·t‖₁ ≤ 1 (no term exceeds 1/k!: nothing
// cancels); beyond that, expm of M·t (its row for row_at()). For fixed-size M (no heap
// allocation).
template <typename Matrix>
class ExpmSeries {
 public:
  static constexpr int kTerms = 22;
  using Row = Eigen::Matrix<typename Matrix::Scalar, 1, Matrix::ColsAtCompileTime>;

  explicit ExpmSeries(const Matrix& m) : m_(m) {
    norm_ = m.cwiseAbs().colwise().sum().maxCoeff();
    Matrix c = Matrix::Identity();
    coefficients_[0] = c;
    for (int k = 1; k < kTerms; ++k) {
      c = (c * m) / static_cast<double>(k);
      coefficients_[static_cast<std::size_t>(k)] = c;
    }
  }

  Matrix at(double t) const {
    if (!(norm_ * std::abs(t) <= 1.0)) {
      return expm(Matrix(m_ * t));
    }
    const int terms = terms_for(t);
    Matrix sum = coefficients_[static_cast<std::size_t>(terms - 1)];
    for (int k = terms - 2; k >= 0; --k) {
      sum = sum * t + coefficients_[static_cast<std::size_t>(k)];
    }
    return sum;
  }

  Row row_at(int row, double t) const {
    if (!(norm_ * std::abs(t) <= 1.0)) {
      return expm(Matrix(m_ * t)).row(row);
    }
    const int terms = terms_for(t);
    Row sum = coefficients_[static_cast<std::size_t>(terms - 1)].row(row);
    for (int k = terms - 2; k >= 0; --k) {
      sum = sum * t + coefficients_[static_cast<std::size_t>(k)].row(row);
    }
    return sum;
  }

 private:
  // Terms 0..n−1, n the first k with (‖M‖₁·|t|)^k / k! < 1e-18 (a bound on ‖M^k t^k / k!‖₁).
  int terms_for(double t) const {
    const double x = norm_ * std::abs(t);
    double bound = 1.0;
    int k = 1;
    while (k < kTerms && bound >= 1e-18) {
      bound *= x / static_cast<double>(k);
      ++k;
    }
    return k;
  }

  Matrix m_;
  double norm_ = 0.0;
  std::array<Matrix, kTerms> coefficients_{};
};

}  // namespace adpilot::math
