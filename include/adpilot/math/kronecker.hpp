// Kronecker data features exactly as in the report's Notations: vec, vecs, vecv, and the
// Kronecker product of two vectors. vecv(x)ᵀ·vecs(P) = xᵀPx for symmetric P (the factor 2 sits
// on the off-diagonal entries of vecs, not in vecv). Fixed-size, header-only, allocation-free.
#pragma once

#include <Eigen/Core>

namespace adpilot::math {

// Number of distinct entries of a symmetric n×n matrix: n(n+1)/2.
constexpr int tri(int n) {
  return n * (n + 1) / 2;
}

// vec(T) = [t_1ᵀ, …, t_cᵀ]ᵀ, the columns of T stacked (column-major order).
template <int R, int C>
Eigen::Matrix<double, R * C, 1> vec(const Eigen::Matrix<double, R, C>& t) {
  Eigen::Matrix<double, R * C, 1> out;
  for (int c = 0; c < C; ++c) {
    for (int r = 0; r < R; ++r) {
      out(c * R + r) = t(r, c);
    }
  }
  return out;
}

// Inverse of vec().
template <int R, int C>
Eigen::Matrix<double, R, C> unvec(const Eigen::Matrix<double, R * C, 1>& v) {
  Eigen::Matrix<double, R, C> out;
  for (int c = 0; c < C; ++c) {
    for (int r = 0; r < R; ++r) {
      out(r, c) = v(c * R + r);
    }
  }
  return out;
}

// vecs(P) = [p11, 2p12, …, 2p1n, p22, 2p23, …, 2p(n−1)n, pnn]ᵀ for symmetric P.
// Only the upper triangle of P is read.
template <int N>
Eigen::Matrix<double, tri(N), 1> vecs(const Eigen::Matrix<double, N, N>& p) {
  Eigen::Matrix<double, tri(N), 1> out;
  int k = 0;
  for (int i = 0; i < N; ++i) {
    for (int j = i; j < N; ++j) {
      out(k++) = (i == j) ? p(i, i) : 2.0 * p(i, j);
    }
  }
  return out;
}

// Inverse of vecs(): the symmetric matrix whose vecs is v.
template <int N>
Eigen::Matrix<double, N, N> unvecs(const Eigen::Matrix<double, tri(N), 1>& v) {
  Eigen::Matrix<double, N, N> out;
  int k = 0;
  for (int i = 0; i < N; ++i) {
    for (int j = i; j < N; ++j) {
      const double value = (i == j) ? v(k) : 0.5 * v(k);
      out(i, j) = value;
      out(j, i) = value;
      ++k;
    }
  }
  return out;
}

// vecv(v) = [v1², v1v2, …, v1vn, v2², v2v3, …, vn²]ᵀ.
template <int N>
Eigen::Matrix<double, tri(N), 1> vecv(const Eigen::Matrix<double, N, 1>& v) {
  Eigen::Matrix<double, tri(N), 1> out;
  int k = 0;
  for (int i = 0; i < N; ++i) {
    for (int j = i; j < N; ++j) {
      out(k++) = v(i) * v(j);
    }
  }
  return out;
}

// a ⊗ b for column vectors: entry i·B + j is a_i·b_j.
template <int A, int B>
Eigen::Matrix<double, A * B, 1> kron(const Eigen::Matrix<double, A, 1>& a,
                                     const Eigen::Matrix<double, B, 1>& b) {
  Eigen::Matrix<double, A * B, 1> out;
  for (int i = 0; i < A; ++i) {
    for (int j = 0; j < B; ++j) {
      out(i * B + j) = a(i) * b(j);
    }
  }
  return out;
}

}  // namespace adpilot::math
