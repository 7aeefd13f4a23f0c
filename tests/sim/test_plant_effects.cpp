// The simulated car's plant effects against independent truth: the servo lag's closed-form step
// response, the Fiala force against a numerical integration of the brush model, the Fiala plant
// against the linear plant of eqs. (1)–(2) for tiny inputs, and the state covariance under the
// lateral disturbances against the Lyapunov recursion of the linear model.
#include <Eigen/Dense>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>

#include "adpilot/math/expm.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/sim/effects.hpp"
#include "adpilot/sim/vehicle.hpp"
#include "support/default_car.hpp"

using adpilot::model::Discretisation;
using adpilot::sim::LateralDisturbance;
using adpilot::sim::PlantEffects;
using adpilot::sim::SimVehicle;
using adpilot::sim::TyreModel;

namespace {

constexpr double kDt = 0.083 / 8;  // config/sim.yaml's physics step

adpilot::model::LateralParams car_at(double speed, double dt) {
  auto p = adpilot::test::default_car();
  p.speed_mps = speed;
  p.sample_time_s = dt;
  return p;
}

// The brush model's lateral force by direct numerical integration over the contact patch
// [−a, a] (leading edge +a): each bristle carries the smaller of its elastic force
// c_p·(a − x)·|s| and the friction limit μ·q(x), q(x) = 3F_z/(4a)·(1 − x²/a²), with
// c_p = C/(2a²). Midpoint rule; the answer does not depend on a.
double brush_force_numerical(double s, double c, double mu, double fz) {
  const double a = 0.02;
  const double cp = c / (2.0 * a * a);
  const int n = 400000;
  const double h = 2.0 * a / n;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = -a + (i + 0.5) * h;
    const double elastic = cp * (a - x) * std::abs(s);
    const double limit = mu * 3.0 * fz / (4.0 * a) * (1.0 - x * x / (a * a));
    sum += std::min(elastic, limit);
  }
  return std::copysign(sum * h, s);
}

}  // namespace

TEST_CASE("servo lag: the road wheel's step response is 1 - exp(-t/tau) at the physics steps",
          "[sim][effects]") {
  const double tau = 0.05, step = 0.2;
  PlantEffects fx;
  fx.servo_time_constant_s = tau;
  for (double speed : {0.0, 0.3}) {  // at standstill too: the servo does not need the car to move
    SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2, fx);
    v.reset(0.0, 0.0, 0.0, speed);
    for (int k = 1; k <= 40; ++k) {
      v.step(step, speed, kDt);
      const double expected = step * (1.0 - std::exp(-k * kDt / tau));
      CHECK(std::abs(v.state().road_wheel_rad - expected) < 1e-15);
    }
  }
}

TEST_CASE("servo lag: the lateral state is the exact solution of eqs. (1)-(2) driven by the lag",
          "[sim][effects]") {
  // Second method: the 5-state ODE [x, δ] integrated with RK4 at 1/200 of the physics step.
  const double tau = 0.05, cmd = 0.1, speed = 0.3;
  PlantEffects fx;
  fx.servo_time_constant_s = tau;
  SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2, fx);
  v.reset(0.0, 0.0, 0.0, speed);
  const int steps = 24;
  for (int k = 0; k < steps; ++k) {
    v.step(cmd, speed, kDt);
  }
  const auto c = adpilot::model::continuous_lateral_model(car_at(speed, kDt));
  Eigen::Matrix<double, 5, 5> f = Eigen::Matrix<double, 5, 5>::Zero();
  f.topLeftCorner<4, 4>() = c.a;
  f.block<4, 1>(0, 4) = c.b;
  f(4, 4) = -1.0 / tau;
  Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
  g(4) = cmd / tau;
  Eigen::Matrix<double, 5, 1> z = Eigen::Matrix<double, 5, 1>::Zero();
  const int fine = 200 * steps;
  const double h = steps * kDt / fine;
  auto rate = [&](const Eigen::Matrix<double, 5, 1>& s) { return (f * s + g).eval(); };
  for (int i = 0; i < fine; ++i) {
    const auto k1 = rate(z);
    const auto k2 = rate(z + 0.5 * h * k1);
    const auto k3 = rate(z + 0.5 * h * k2);
    const auto k4 = rate(z + h * k3);
    z += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  const Eigen::Vector4d x = v.lateral_state(0.0);
  INFO("sim " << x.transpose() << " vs fine RK4 " << z.head<4>().transpose());
  CHECK((x - z.head<4>()).cwiseAbs().maxCoeff() < 1e-10 * z.head<4>().cwiseAbs().maxCoeff());
  CHECK(v.state().road_wheel_rad == Approx(z(4)).epsilon(1e-12));
}

TEST_CASE("Fiala force equals the brush model integrated over the contact patch",
          "[sim][effects]") {
  const double c = 5.0, mu = 0.8;
  const double fz = adpilot::sim::front_tyre_load_n(3.0, 0.156, 0.156);
  CHECK(fz == Approx(3.0 * 9.80665 / 4.0).epsilon(1e-15));  // l_f = l_r: a quarter of m·g
  const double slide = 3.0 * mu * fz / c;                   // |tan α| of full sliding
  for (double lambda : {0.01, 0.2, 0.5, 0.8, 0.99, 1.5, 4.0}) {
    for (double sign : {1.0, -1.0}) {
      const double s = sign * lambda * slide;
      const double f = adpilot::sim::fiala_lateral_force(s, c, mu, fz);
      const double numerical = brush_force_numerical(s, c, mu, fz);
      // The same law written differently: μF_z·(1 − (1 − λ)³) below sliding.
      const double factored =
          std::copysign(mu * fz * (1.0 - std::pow(1.0 - std::min(lambda, 1.0), 3.0)), s);
      INFO("lambda " << lambda << ": " << f << " vs brush " << numerical);
      CHECK(f == Approx(numerical).epsilon(1e-8));
      CHECK(f == Approx(factored).epsilon(1e-13));
    }
  }
}

TEST_CASE("Fiala force is C tan(alpha) to first order and saturates at mu Fz", "[sim][effects]") {
  const double c = 5.0, mu = 0.8, fz = 7.0;
  const double theta = c / (3.0 * mu * fz);
  for (double s : {1e-6, 1e-4, 1e-3}) {
    const double f = adpilot::sim::fiala_lateral_force(s, c, mu, fz);
    // F/(C s) = 1 − θ s + θ² s²/3: the first-order term alone, to second order.
    CHECK(std::abs(f / (c * s) - (1.0 - theta * s)) <= theta * theta * s * s / 3.0 + 1e-15);
  }
  const double slide = 1.0 / theta;
  CHECK(adpilot::sim::fiala_lateral_force(slide, c, mu, fz) == mu * fz);
  CHECK(adpilot::sim::fiala_lateral_force(-10.0 * slide, c, mu, fz) == -mu * fz);
  CHECK(adpilot::sim::fiala_lateral_force(0.999999 * slide, c, mu, fz) ==
        Approx(mu * fz).epsilon(1e-12));  // continuous, with a zero slope, at full sliding
  double previous = 0.0;
  for (int i = 1; i <= 100; ++i) {  // monotone up to saturation
    const double f = adpilot::sim::fiala_lateral_force(i * 0.01 * slide, c, mu, fz);
    CHECK(f > previous);
    previous = f;
  }
}

TEST_CASE("Fiala plant with tiny steering follows the linear plant (RK4 of fourth order)",
          "[sim][effects]") {
  const double speed = 0.3;
  auto run = [&](TyreModel tyre, double delta, double dt) {
    PlantEffects fx;
    fx.tyre = tyre;
    SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2, fx);
    v.reset(0.0, 0.0, 0.0, speed);
    const int n = static_cast<int>(std::lround(2.0 / dt));  // 2 s
    for (int k = 0; k < n; ++k) {
      v.step(delta * std::sin(3.0 * k * dt), speed, dt);
    }
    return v.lateral_state(0.0);
  };
  // Slip λ ≈ 1e-4 rad × 5 N/rad / (3 × 0.8 × 7.35 N) ≈ 3e-5: the force law is linear to that
  // relative order; RK4's global error at h·|λ_max| ≈ 0.0104 × 22 s⁻¹ ≈ 0.23 is ≈ 1e-5 relative.
  const double delta = 1e-4;
  const Eigen::Vector4d lin = run(TyreModel::kLinear, delta, kDt);
  const Eigen::Vector4d fia = run(TyreModel::kFiala, delta, kDt);
  const double scale = lin.cwiseAbs().maxCoeff();
  REQUIRE(scale > 0.0);
  INFO("linear " << lin.transpose() << " Fiala " << fia.transpose());
  CHECK((fia - lin).cwiseAbs().maxCoeff() < 2e-4 * scale);
  // Fourth order: with the force law linear to 1e-10 (δ = 1e-9), halving the step divides the
  // difference from the exact ZOH plant by ≈ 2⁴ = 16.
  const double d1 = (run(TyreModel::kFiala, 1e-9, kDt) - run(TyreModel::kLinear, 1e-9, kDt)).norm();
  const double d2 =
      (run(TyreModel::kFiala, 1e-9, kDt / 2) - run(TyreModel::kLinear, 1e-9, kDt / 2)).norm();
  INFO("RK4 error " << d1 << " at h, " << d2 << " at h/2");
  CHECK(d1 / d2 > 12.0);
  CHECK(d1 / d2 < 20.0);
}

namespace {

// ∫₀^dt exp(Ac·s) ds · e_col by composite Simpson (the second method beside the simulator's
// augmented exponential).
Eigen::Vector4d held_input_column(const Eigen::Matrix4d& ac, int col, double dt) {
  const int n = 64;  // even
  const double h = dt / n;
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  for (int i = 0; i <= n; ++i) {
    const double w = (i == 0 || i == n) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
    const Eigen::Matrix4d e = adpilot::math::expm(Eigen::Matrix4d(ac * (i * h)));
    sum += w * e.col(col);
  }
  return sum * h / 3.0;
}

// Sample covariance over `runs` independent seeded runs of `steps` physics steps at zero
// steering, disturbed by sim::DisturbanceSource.
Eigen::Matrix4d monte_carlo_covariance(double gust_n, double gust_tau, double roughness, int runs,
                                       int steps) {
  const double speed = 0.3;
  Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
  Eigen::Vector4d mean = Eigen::Vector4d::Zero();
  for (int r = 0; r < runs; ++r) {
    adpilot::sim::DisturbanceSource d(gust_n, gust_tau, roughness, 0.083,
                                      static_cast<std::uint64_t>(1000 + r));
    SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2);
    v.reset(0.0, 0.0, 0.0, speed);
    for (int k = 0; k < steps; ++k) {
      v.step(0.0, speed, kDt, d.advance(kDt));
    }
    const Eigen::Vector4d x = v.lateral_state(0.0);
    mean += x;
    sum += x * x.transpose();
  }
  mean /= runs;
  return sum / runs - mean * mean.transpose();
}

}  // namespace

TEST_CASE("white yaw disturbance: the state covariance is the Lyapunov recursion's",
          "[sim][effects]") {
  // x_{k+1} = A x_k + g w_k with w_k ~ N(0, σ_a²), σ_a = σ_r/√(dt·t_s) (effects.hpp), from
  // P_0 = 0: P_{k+1} = A P_k Aᵀ + σ_a² g gᵀ. Zero steering: the heading integrates the yaw
  // rate, so P grows (no stationary solution); compared after 0.5 s.
  const double sigma_r = 0.01, ts = 0.083;
  const int steps = 48, runs = 8000;
  const auto car = car_at(0.3, kDt);
  const auto m = adpilot::model::zoh_lateral_model(car);
  const Eigen::Vector4d g =
      held_input_column(adpilot::model::continuous_lateral_model(car).a, 3, kDt);
  const double var_a = sigma_r * sigma_r / (kDt * ts);
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  for (int k = 0; k < steps; ++k) {
    p = m.a * p * m.a.transpose() + var_a * g * g.transpose();
  }
  const Eigen::Matrix4d got = monte_carlo_covariance(0.0, 0.5, sigma_r, runs, steps);
  // A sample variance of n Gaussian draws has relative standard error √(2/(n−1)) = 1.6 %
  // here: 5 standard errors = 8 %.
  const double tol = 5.0 * std::sqrt(2.0 / (runs - 1));
  for (int i = 0; i < 4; ++i) {
    INFO("state " << i + 1 << ": Monte Carlo " << got(i, i) << " vs Lyapunov " << p(i, i));
    CHECK(p(i, i) > 0.0);
    CHECK(std::abs(got(i, i) / p(i, i) - 1.0) < tol);
  }
}

TEST_CASE("Gauss-Markov side force: the state covariance is the augmented Lyapunov recursion's",
          "[sim][effects]") {
  // z = [x, F]: z_{k+1} = [[A, g_F], [0, φ]] z_k + [0, σ_F √(1 − φ²)] n_k, φ = exp(−dt/τ_F),
  // F_0 ~ N(0, σ_F²) (the stationary law) and g_F = ∫ exp(Ac s) ds e2 / m.
  const double sigma_f = 0.05, tau_f = 0.5;
  const int steps = 96, runs = 8000;
  const auto car = car_at(0.3, kDt);
  const auto m = adpilot::model::zoh_lateral_model(car);
  const Eigen::Vector4d gf =
      held_input_column(adpilot::model::continuous_lateral_model(car).a, 1, kDt) / car.mass_kg;
  const double phi = std::exp(-kDt / tau_f);
  Eigen::Matrix<double, 5, 5> a = Eigen::Matrix<double, 5, 5>::Zero();
  a.topLeftCorner<4, 4>() = m.a;
  a.block<4, 1>(0, 4) = gf;
  a(4, 4) = phi;
  Eigen::Matrix<double, 5, 5> p = Eigen::Matrix<double, 5, 5>::Zero();
  p(4, 4) = sigma_f * sigma_f;
  Eigen::Matrix<double, 5, 5> q = Eigen::Matrix<double, 5, 5>::Zero();
  q(4, 4) = sigma_f * sigma_f * (1.0 - phi * phi);
  // The force of step k is drawn before the step: the first step already sees F_0.
  for (int k = 0; k < steps; ++k) {
    p = a * p * a.transpose() + q;
  }
  // p now holds Cov(x_steps) in its top-left corner (the last q only adds to F's variance).
  const Eigen::Matrix4d got = monte_carlo_covariance(sigma_f, tau_f, 0.0, runs, steps);
  const double tol = 5.0 * std::sqrt(2.0 / (runs - 1));
  for (int i : {0, 1}) {
    INFO("state " << i + 1 << ": Monte Carlo " << got(i, i) << " vs Lyapunov " << p(i, i));
    CHECK(std::abs(got(i, i) / p(i, i) - 1.0) < tol);
  }
  // This car is symmetric (l_f = l_r, C_f = C_r): a side force at the centre of mass turns it
  // neither in the model nor in the simulation.
  CHECK(p(3, 3) == 0.0);
  CHECK(got(3, 3) == 0.0);
}
