// vec / vecs / vecv / kron against their definitions in the report's Notations.
#include <catch2/catch.hpp>

#include "adpilot/math/kronecker.hpp"
#include "adpilot/math/random.hpp"

using adpilot::math::kron;
using adpilot::math::unvec;
using adpilot::math::unvecs;
using adpilot::math::vec;
using adpilot::math::vecs;
using adpilot::math::vecv;

TEST_CASE("vecs and vecv follow the report's ordering and factor-2 convention") {
  Eigen::Matrix3d p;
  p << 1, 2, 3,  //
      2, 4, 5,   //
      3, 5, 6;
  const Eigen::Matrix<double, 6, 1> s = vecs<3>(p);
  // [p11, 2p12, 2p13, p22, 2p23, p33]
  CHECK(s(0) == 1);
  CHECK(s(1) == 4);
  CHECK(s(2) == 6);
  CHECK(s(3) == 4);
  CHECK(s(4) == 10);
  CHECK(s(5) == 6);
  const Eigen::Vector3d v(2, -3, 5);
  const Eigen::Matrix<double, 6, 1> w = vecv<3>(v);
  // [v1², v1v2, v1v3, v2², v2v3, v3²]
  CHECK(w(0) == 4);
  CHECK(w(1) == -6);
  CHECK(w(2) == 10);
  CHECK(w(3) == 9);
  CHECK(w(4) == -15);
  CHECK(w(5) == 25);
  CHECK(unvecs<3>(s) == p);
}

TEST_CASE("vecv(x)'vecs(P) equals x'Px for random symmetric P") {
  adpilot::math::Random rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Matrix4d a;
    Eigen::Vector4d x;
    for (int i = 0; i < 4; ++i) {
      x(i) = rng.normal();
      for (int j = 0; j < 4; ++j) {
        a(i, j) = rng.normal();
      }
    }
    const Eigen::Matrix4d p = a + a.transpose();
    const double quadratic = x.dot(p * x);
    CHECK(vecv<4>(x).dot(vecs<4>(p)) == Approx(quadratic).epsilon(1e-12).margin(1e-12));
  }
}

TEST_CASE("vec stacks columns and kron satisfies vec(XYZ) = (Z' kron X) vec(Y) for vectors") {
  Eigen::Matrix<double, 2, 3> t;
  t << 1, 2, 3,  //
      4, 5, 6;
  const Eigen::Matrix<double, 6, 1> v = vec<2, 3>(t);
  const double expected[] = {1, 4, 2, 5, 3, 6};
  for (int i = 0; i < 6; ++i) {
    CHECK(v(i) == expected[i]);
  }
  CHECK((unvec<2, 3>(v)) == t);
  // u'Gx = (x ⊗ u)'vec(G) for G m×n: the identity eq. (15) relies on.
  adpilot::math::Random rng(11);
  Eigen::Matrix<double, 2, 4> g;
  Eigen::Vector4d x;
  Eigen::Vector2d u;
  for (int i = 0; i < 2; ++i) {
    u(i) = rng.normal();
    for (int j = 0; j < 4; ++j) {
      g(i, j) = rng.normal();
    }
  }
  for (int j = 0; j < 4; ++j) {
    x(j) = rng.normal();
  }
  CHECK((kron<4, 2>(x, u)).dot(vec<2, 4>(g)) == Approx(u.dot(g * x)).epsilon(1e-12));
}

TEST_CASE("Random is reproducible and its normals have unit variance") {
  adpilot::math::Random a(42), b(42);
  for (int i = 0; i < 10; ++i) {
    CHECK(a.next_u64() == b.next_u64());
  }
  adpilot::math::Random rng(3);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    sum += z;
    sum2 += z * z;
  }
  // Standard error of the mean is 1/sqrt(n) ≈ 0.0022; of the variance ≈ sqrt(2/n) ≈ 0.0032.
  CHECK(std::abs(sum / n) < 0.01);
  CHECK(std::abs(sum2 / n - 1.0) < 0.015);
}
