// Lateral error model (eqs. 1–2): Euler form against the printed formulas, ZOH form against
// SciPy 1.17.1's scipy.linalg.expm of the block matrix, expm against Eigen's unsupported
// MatrixFunctions module (Padé approximant: a second, independent method).
#include <catch2/catch.hpp>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>

#include "adpilot/math/expm.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/default_car.hpp"

using namespace adpilot::model;

namespace {
using adpilot::test::default_car;
}  // namespace

TEST_CASE("Euler form reproduces eq. (2) entry by entry") {
  LateralParams p = default_car();
  p.cornering_rear_n_per_rad = 7.0;  // asymmetric, so every entry is exercised
  p.cg_to_rear_m = 0.12;
  const double ts = p.sample_time_s, m = p.mass_kg, iz = p.yaw_inertia_kgm2, vx = p.speed_mps;
  const double cf = p.cornering_front_n_per_rad, cr = p.cornering_rear_n_per_rad;
  const double lf = p.cg_to_front_m, lr = p.cg_to_rear_m;
  const LateralModel d = euler_lateral_model(p);
  CHECK(d.a(0, 0) == 1.0);
  CHECK(d.a(0, 1) == Approx(ts));
  CHECK(d.a(1, 1) == Approx(1 - (2 * cf + 2 * cr) / (m * vx) * ts));
  CHECK(d.a(1, 2) == Approx((2 * cf + 2 * cr) / m * ts));
  CHECK(d.a(1, 3) == Approx((-2 * cf * lf + 2 * cr * lr) / (m * vx) * ts));
  CHECK(d.a(2, 3) == Approx(ts));
  CHECK(d.a(3, 1) == Approx(-(2 * cf * lf - 2 * cr * lr) / (iz * vx) * ts));
  CHECK(d.a(3, 2) == Approx((2 * cf * lf - 2 * cr * lr) / iz * ts));
  CHECK(d.a(3, 3) == Approx(1 - (2 * cf * lf * lf + 2 * cr * lr * lr) / (iz * vx) * ts));
  CHECK(d.b(1) == Approx(2 * cf / m * ts));
  CHECK(d.b(3) == Approx(2 * cf * lf / iz * ts));
  CHECK(d.b(0) == 0.0);
  CHECK(d.b(2) == 0.0);
}

TEST_CASE("ZOH form matches SciPy's expm of [[Ac, Bc], [0, 0]]·t_s for the default car") {
  const LateralModel d = zoh_lateral_model(default_car());
  const double a_scipy[16] = {1.0,
                              0.03788490882934228,
                              0.013534527351197315,
                              0.0002802499347723731,
                              0.0,
                              0.1581131371257266,
                              0.252566058862282,
                              0.0076296248294479875,
                              0.0,
                              0.0,
                              1.0,
                              0.03920341369164344,
                              0.0,
                              0.0,
                              0.0,
                              0.17397898216464525};
  const double b_scipy[4] = {0.00690576976639072, 0.1319608203174384, 0.04211210221957362,
                             0.7942509786878411};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      CHECK(d.a(i, j) == Approx(a_scipy[4 * i + j]).epsilon(1e-12).margin(1e-15));
    }
    CHECK(d.b(i) == Approx(b_scipy[i]).epsilon(1e-12));
  }
}

namespace {

// An augmented [[A, B], [0, 0]]-shaped test matrix: fast and slow modes, couplings, ‖M‖₁ = 44.
Eigen::Matrix<double, 5, 5> augmented_test_matrix() {
  Eigen::Matrix<double, 5, 5> m;
  m << 0.1, 2.0, -1.0, 0.0, 0.3,   //
      -3.0, -40.0, 5.0, 0.2, 1.0,  //
      0.0, 0.0, 0.0, 1.0, 0.0,     //
      0.5, -2.0, 3.0, -9.0, 4.0,   //
      0.0, 0.0, 0.0, 0.0, 0.0;
  return m;
}

}  // namespace

TEST_CASE("expm agrees with Eigen's Pade-based MatrixExponential") {
  const Eigen::MatrixXd m = augmented_test_matrix();
  for (double scale : {0.01, 0.083, 1.0}) {
    const Eigen::MatrixXd ours = adpilot::math::expm(m * scale);
    const Eigen::MatrixXd pade = (m * scale).exp();
    CHECK((ours - pade).norm() / pade.norm() < 1e-13);
    // The fixed-size instantiation (the simulated plant's and the identification's) too.
    const Eigen::Matrix<double, 5, 5> fixed =
        adpilot::math::expm(Eigen::Matrix<double, 5, 5>(m * scale));
    CHECK((fixed - pade).norm() / pade.norm() < 1e-13);
  }
}

TEST_CASE("ExpmSeries gives exp(M t) and its rows for every t from one set of coefficients") {
  const Eigen::Matrix<double, 5, 5> m = augmented_test_matrix();
  const adpilot::math::ExpmSeries<Eigen::Matrix<double, 5, 5>> series(m);
  // ‖M‖₁ = 44: the Horner sums up to t = 1/44, the full exponential beyond.
  for (double t : {0.0, 1e-5, 0.001, 0.005, 0.0227, 0.03, 0.5}) {
    const Eigen::MatrixXd pade = Eigen::MatrixXd(m * t).exp();
    INFO("t " << t);
    const double bound = t * 44.0 <= 1.0 ? 1e-14 : 1e-13;
    CHECK((series.at(t) - pade).norm() / pade.norm() <= bound);
    for (int row = 0; row < 5; ++row) {
      CHECK((series.row_at(row, t) - pade.row(row)).norm() / pade.row(row).norm() <= bound);
    }
  }
}

TEST_CASE("ZOH and Euler agree to first order as t_s shrinks") {
  LateralParams p = default_car();
  double previous = 0.0;
  for (double ts : {0.004, 0.002, 0.001}) {
    p.sample_time_s = ts;
    const double diff = (zoh_lateral_model(p).a - euler_lateral_model(p).a).norm();
    if (previous > 0.0) {
      CHECK(diff / previous == Approx(0.25).epsilon(0.1));  // O(t_s²) difference
    }
    previous = diff;
  }
}

TEST_CASE("Parameters out of range are named in the validation message") {
  LateralParams p = default_car();
  CHECK(validate(p).empty());
  p.speed_mps = 0.0;
  CHECK(validate(p).find("speed_mps") != std::string::npos);
  p = default_car();
  p.mass_kg = std::nan("");
  CHECK(validate(p).find("mass_kg") != std::string::npos);
}

TEST_CASE("Discretisation names round-trip") {
  Discretisation d{};
  REQUIRE(parse_discretisation("euler", &d));
  CHECK(d == Discretisation::kEuler);
  REQUIRE(parse_discretisation("zoh", &d));
  CHECK(std::string(to_string(d)) == "zoh");
  CHECK_FALSE(parse_discretisation("exact", &d));
}

TEST_CASE(
    "The servo model's ZOH matches RK4 integration of tau·d(delta)/dt = u - delta with eq. (1)") {
  // A second method: eq. (1) driven by the road wheel δ, δ by the servo, integrated by classic
  // RK4 over t_s in 20,000 steps from each unit state and from u = 1.
  LateralParams p = default_car();
  p.speed_mps = 0.2903;
  p.sample_time_s = 0.083;
  const double tau = 0.05;
  const LateralModel c = continuous_lateral_model(p);
  const ServoLateralModel zoh = zoh_servo_lateral_model(p, tau);
  const auto rhs = [&](const Eigen::Matrix<double, 5, 1>& z, double u) {
    Eigen::Matrix<double, 5, 1> dz;
    dz.head<4>() = c.a * z.head<4>() + c.b * z(4);
    dz(4) = (u - z(4)) / tau;
    return dz;
  };
  const int n = 20000;
  const double h = p.sample_time_s / n;
  for (int col = 0; col <= 5; ++col) {
    Eigen::Matrix<double, 5, 1> z = Eigen::Matrix<double, 5, 1>::Zero();
    const double u = col == 5 ? 1.0 : 0.0;
    if (col < 5) {
      z(col) = 1.0;
    }
    for (int i = 0; i < n; ++i) {
      const auto k1 = rhs(z, u);
      const auto k2 = rhs(z + 0.5 * h * k1, u);
      const auto k3 = rhs(z + 0.5 * h * k2, u);
      const auto k4 = rhs(z + h * k3, u);
      z += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    const Eigen::Matrix<double, 5, 1> expected = col == 5 ? zoh.b : zoh.a.col(col);
    INFO("column " << col);
    CHECK((z - expected).norm() < 1e-10 * std::max(1.0, expected.norm()));
  }
}

TEST_CASE("The servo model tends to eqs. (1)-(2) with delta = u as tau goes to zero") {
  LateralParams p = default_car();
  p.speed_mps = 0.2903;
  p.sample_time_s = 0.083;
  const LateralModel plain = zoh_lateral_model(p);
  const ServoLateralModel fast = zoh_servo_lateral_model(p, 1e-6);
  // The road wheel reaches u within microseconds: x follows the plain ZOH model from δ = u.
  CHECK((fast.b.head<4>() - plain.b).norm() < 1e-5 * plain.b.norm());
  CHECK((fast.a.topLeftCorner<4, 4>() - plain.a).norm() < 1e-9 * plain.a.norm());
  CHECK(std::abs(fast.b(4) - 1.0) < 1e-9);
}
