// The observer of x2 and x4 on an identified model (estimation/lateral_observer.hpp) against
// the independent truth of a simulated linear plant: eqs. (1)-(2) discretised exactly (ZOH), the
// states it produces, and the kinematic reading x2 = v·sin(x3) that the observer replaces.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "adpilot/estimation/lateral_observer.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/default_car.hpp"

namespace {

using namespace adpilot;

struct Errors {
  double observer_x2 = 0.0;  // RMS over the scored steps
  double kinematic_x2 = 0.0;
  double observer_x4 = 0.0;
  double measured_x4 = 0.0;
};

// (run() and run_servo() below: one simulation, run_plant().)
Errors run_plant(double servo_tau_s, bool observer_servo, double sigma_x1, double sigma_x3,
                 double sigma_x4, int steps, int scored_from);

// Steers the plant with u = −K0·x (report K0 with margin) plus a 0.2 rad exploration from x0,
// measures x1, x3, x4 with the given noise and runs the observer from the kinematic start.
Errors run(double sigma_x1, double sigma_x3, double sigma_x4, int steps, int scored_from) {
  return run_plant(0.0, false, sigma_x1, sigma_x3, sigma_x4, steps, scored_from);
}

}  // namespace

TEST_CASE("with exact measurements of x1 x3 x4 the observer converges to the plant's x2",
          "[estimation][observer]") {
  const Errors e = run(0.0, 0.0, 0.0, 200, 150);
  INFO("observer " << e.observer_x2 << " m/s, kinematic " << e.kinematic_x2 << " m/s");
  // The side slip makes v·sin(x3) wrong by centimetres per second under this steering ...
  REQUIRE(e.kinematic_x2 > 5e-3);
  // ... while the observer's error decays geometrically from its kinematic start (the floors on
  // the measurement noise keep its gain finite, so it converges, not jumps).
  CHECK(e.observer_x2 < 1e-6);
  CHECK(e.observer_x4 < 1e-6);
}

TEST_CASE("under Marvelmind and gyro noise the observer's x2 is far closer to the plant's",
          "[estimation][observer]") {
  // ±2 cm fixes as the pose filter passes them on, heading and yaw rate to 0.01.
  const Errors e = run(0.02, 0.01, 0.01, 600, 100);
  INFO("x2 RMS: observer " << e.observer_x2 << ", kinematic " << e.kinematic_x2
                           << "; x4 RMS: observer " << e.observer_x4 << ", measured "
                           << e.measured_x4);
  CHECK(e.observer_x2 < 0.5 * e.kinematic_x2);
  CHECK(e.observer_x4 < e.measured_x4);
}

TEST_CASE("an observer update with a non-finite measurement is refused and changes nothing",
          "[estimation][observer]") {
  estimation::LateralObserver obs;
  const Eigen::Vector4d x0(0.1, 0.02, 0.03, 0.0);
  obs.initialise(x0, Eigen::Matrix4d::Identity() * 1e-4);
  Eigen::Vector4d z = x0;
  z(0) = std::nan("");
  CHECK_FALSE(obs.update(z, Eigen::Matrix4d::Identity() * 1e-4));
  CHECK(obs.x() == x0);
  Eigen::Matrix4d bad = Eigen::Matrix4d::Identity() * 1e-4;
  bad(0, 2) = bad(2, 0) = std::nan("");  // a corrupt covariance
  CHECK_FALSE(obs.update(x0, bad));
  CHECK(obs.x() == x0);
}

namespace {

// The plant, behind a steering servo of servo_tau_s (model::ServoLateralModel, its ZOH checked
// against RK4 in the model's tests) or none (0), under u = −K0·x + exploration; the observer uses
// the servo's 5-state model (observer_servo) or the 4-state model.
Errors run_plant(double servo_tau_s, bool observer_servo, double sigma_x1, double sigma_x3,
                 double sigma_x4, int steps, int scored_from) {
  const model::LateralParams p = test::default_car();  // config/sim.yaml's, 0.3 m/s, 0.083 s
  const model::LateralModel plain = model::zoh_lateral_model(p);
  // The plant on z = (x, δ): behind the servo, or without one δ = u (F = [[A, 0], [0, 0]]).
  model::ServoLateralModel plant;
  if (servo_tau_s > 0.0) {
    plant = model::zoh_servo_lateral_model(p, servo_tau_s);
  } else {
    plant.a.setZero();
    plant.a.topLeftCorner<4, 4>() = plain.a;
    plant.b << plain.b, 1.0;
  }
  const Eigen::RowVector4d k(0.950, 0.0, 1.223, 0.0);
  std::mt19937_64 rng(12);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix<double, 5, 1> zt;
  zt << 0.1, 0.0, 0.05, 0.0, 0.0;
  Eigen::Matrix4d r = Eigen::Matrix4d::Zero();
  r(0, 0) = sigma_x1 * sigma_x1;
  r(1, 1) = 1.0;
  r(2, 2) = sigma_x3 * sigma_x3;
  r(3, 3) = sigma_x4 * sigma_x4;
  estimation::LateralObserver obs;
  Errors e;
  double u = 0.0;
  for (int i = 0; i < steps; ++i) {
    if (i > 0) {
      zt = plant.a * zt + plant.b * u;
    }
    Eigen::Vector4d z = zt.head<4>();
    z(0) += sigma_x1 * n(rng);
    z(2) += sigma_x3 * n(rng);
    z(3) += sigma_x4 * n(rng);
    z(1) = p.speed_mps * std::sin(z(2));
    if (i == 0) {
      obs.initialise(z, r, u);
    } else {
      if (observer_servo) {
        obs.predict(plant.a, plant.b, u);
      } else {
        obs.predict(plain.a, plain.b, u);
      }
      REQUIRE(obs.update(z, r));
    }
    if (i >= scored_from) {
      e.observer_x2 += std::pow(obs.x()(1) - zt(1), 2);
      e.kinematic_x2 += std::pow(z(1) - zt(1), 2);
      e.observer_x4 += std::pow(obs.x()(3) - zt(3), 2);
      e.measured_x4 += std::pow(z(3) - zt(3), 2);
    }
    u = -(k * z)(0) + 0.2 * (std::sin(0.7 * i) + std::sin(1.9 * i + 1.0)) / 2.0;
  }
  const double count = steps - scored_from;
  e.observer_x2 = std::sqrt(e.observer_x2 / count);
  e.kinematic_x2 = std::sqrt(e.kinematic_x2 / count);
  e.observer_x4 = std::sqrt(e.observer_x4 / count);
  e.measured_x4 = std::sqrt(e.measured_x4 / count);
  return e;
}

}  // namespace

TEST_CASE("behind a steering servo the observer with the servo's model tracks x2 exactly",
          "[estimation][observer]") {
  // Exact measurements: with the servo in its model the observer converges to the plant's x2
  // and x4; with the 4-state model (δ = u at once) it keeps an error the servo's lag causes.
  const Errors servo = run_plant(0.05, true, 0.0, 0.0, 0.0, 200, 150);
  const Errors plain = run_plant(0.05, false, 0.0, 0.0, 0.0, 200, 150);
  INFO("x2 RMS: servo model " << servo.observer_x2 << ", 4-state model " << plain.observer_x2
                              << ", kinematic " << servo.kinematic_x2);
  CHECK(servo.observer_x2 < 1e-6);
  CHECK(servo.observer_x4 < 1e-6);
  CHECK(plain.observer_x2 > 1e3 * servo.observer_x2);
  // Under the car's sensor noise it still beats the kinematic reading.
  const Errors noisy = run_plant(0.05, true, 0.02, 0.01, 0.01, 600, 100);
  CHECK(noisy.observer_x2 < 0.5 * noisy.kinematic_x2);
  CHECK(noisy.observer_x4 < noisy.measured_x4);
}
