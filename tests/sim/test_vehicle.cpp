// sim::SimVehicle against the lateral model: exact ZOH substeps compose to one ZOH step of the
// sample time (piecewise-constant steering), Euler steps match eq. (2), the speed lag and X.
#include <catch2/catch.hpp>
#include <cmath>

#include "adpilot/model/lateral.hpp"
#include "adpilot/sim/vehicle.hpp"
#include "support/default_car.hpp"

using adpilot::model::Discretisation;
using adpilot::sim::SimVehicle;

TEST_CASE("N exact ZOH substeps equal one ZOH step of N*dt (steering held)", "[sim][vehicle]") {
  auto car = adpilot::test::default_car();
  const int n = 8;
  const double ts = 0.083;
  SimVehicle v(car, Discretisation::kZeroOrderHold, 0.2);
  const double speed = 0.3;
  v.reset(0.0, 0.12, 0.05, speed);
  adpilot::sim::VehicleState s = v.state();
  s.y_rate_mps = -0.02;
  s.yaw_rate_radps = 0.1;
  v.set_state(s);
  const Eigen::Vector4d x0 = v.lateral_state(0.0);
  const double delta = 0.1;
  for (int i = 0; i < n; ++i) {
    v.step(delta, speed, ts / n);  // command = speed: the speed stays exactly constant
  }
  car.speed_mps = speed;
  car.sample_time_s = ts;
  const auto m = adpilot::model::discrete_lateral_model(car, Discretisation::kZeroOrderHold);
  const Eigen::Vector4d expected = m.a * x0 + m.b * delta;
  const Eigen::Vector4d got = v.lateral_state(0.0);
  for (int i = 0; i < 4; ++i) {
    CHECK(std::abs(got(i) - expected(i)) < 1e-12);
  }
  CHECK(v.state().speed_mps == speed);
  CHECK(v.model_computations() == 1);  // one (speed, dt) pair: computed once, then cached
}

TEST_CASE("Euler plant: one substep is eq. (2) as printed at the substep", "[sim][vehicle]") {
  auto car = adpilot::test::default_car();
  SimVehicle v(car, Discretisation::kEuler, 0.2);
  v.reset(1.0, -0.05, -0.02, 0.5);
  const Eigen::Vector4d x0 = v.lateral_state(0.0);
  v.step(-0.2, 0.5, 0.01);
  car.speed_mps = 0.5;
  car.sample_time_s = 0.01;
  const auto m = adpilot::model::euler_lateral_model(car);
  const Eigen::Vector4d expected = m.a * x0 + m.b * (-0.2);
  CHECK((v.lateral_state(0.0) - expected).cwiseAbs().maxCoeff() < 1e-15);
  CHECK(v.state().x_m == Approx(1.0 + 0.5 * std::cos(-0.02) * 0.01).epsilon(1e-15));
}

TEST_CASE("speed follows the command with the first-order lag, X integrates it", "[sim][vehicle]") {
  const auto car = adpilot::test::default_car();
  const double tau = 0.2;
  SimVehicle v(car, Discretisation::kZeroOrderHold, tau);
  v.reset(0.0, 0.0, 0.0, 0.0);
  const double dt = 0.01;
  double x_expected = 0.0;
  for (int k = 0; k < 50; ++k) {
    // X uses the speed at the start of each step: v_k = 0.5 (1 − e^{−k dt/τ}).
    x_expected += 0.5 * (1.0 - std::exp(-k * dt / tau)) * dt;
    v.step(0.0, 0.5, dt);
  }
  CHECK(v.state().speed_mps == Approx(0.5 * (1.0 - std::exp(-0.5 / tau))).epsilon(1e-12));
  CHECK(v.state().x_m == Approx(x_expected).epsilon(1e-12));
  CHECK(v.state().y_m == 0.0);  // straight: no steering, no heading
  CHECK(v.longitudinal_accel_mps2() > 0.0);
}

TEST_CASE("lateral state about a lane centre uses the kModelYLeft convention", "[sim][vehicle]") {
  SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2);
  v.reset(2.0, 0.45, 0.1, 0.3);
  const Eigen::Vector4d x = v.lateral_state(0.3);
  CHECK(x(0) == Approx(0.15));  // x1 = Y − y_c: positive = left of the centre line
  CHECK(x(2) == 0.1);
}

TEST_CASE("steering left turns the car left (+Y, +psi)", "[sim][vehicle]") {
  SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2);
  v.reset(0.0, 0.0, 0.0, 0.5);
  for (int k = 0; k < 50; ++k) {
    v.step(0.2, 0.5, 0.01);
  }
  CHECK(v.state().heading_rad > 0.0);
  CHECK(v.state().y_m > 0.0);
  CHECK(v.state().yaw_rate_radps > 0.0);
}

TEST_CASE("at standstill the lateral state holds (the model is singular at V = 0)",
          "[sim][vehicle]") {
  SimVehicle v(adpilot::test::default_car(), Discretisation::kZeroOrderHold, 0.2);
  v.reset(0.0, 0.1, 0.05, 0.0);
  v.step(0.3, 0.0, 0.01);
  CHECK(v.state().y_m == 0.1);
  CHECK(v.state().heading_rad == 0.05);
  CHECK(v.state().x_m == 0.0);
  CHECK(v.model_computations() == 0);
}

TEST_CASE("every (speed, step) pair matches model::zoh_lateral_model", "[sim][vehicle]") {
  auto car = adpilot::test::default_car();
  for (double speed : {0.02, 0.3, 1.0, 3.0}) {
    for (double dt : {1e-4, 0.003, 0.0104, 0.083}) {
      SimVehicle v(car, Discretisation::kZeroOrderHold, 0.2);
      v.reset(0.0, 0.1, -0.05, speed);
      adpilot::sim::VehicleState s = v.state();
      s.y_rate_mps = 0.03;
      s.yaw_rate_radps = -0.2;
      v.set_state(s);
      const Eigen::Vector4d x0 = v.lateral_state(0.0);
      v.step(0.15, speed, dt);
      car.speed_mps = speed;
      car.sample_time_s = dt;
      const auto m = adpilot::model::zoh_lateral_model(car);
      const Eigen::Vector4d expected = m.a * x0 + m.b * 0.15;
      CHECK((v.lateral_state(0.0) - expected).cwiseAbs().maxCoeff() < 1e-13);
    }
  }
}
