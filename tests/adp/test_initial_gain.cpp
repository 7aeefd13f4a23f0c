// K0 with margin from the kinematic bicycle model (adp/initial_gain.hpp). Truth: the matrix
// exponential of the continuous kinematic model (a second discretisation), Hewer's policy
// iteration (Algorithm 1, a second Riccati solver) and the DARE residual, and the closed loop's
// growth rate measured by simulation on the full model of eqs. (1)–(2).
#include <catch2/catch.hpp>

#include <cmath>
#include <stdexcept>

#include "adpilot/adp/initial_gain.hpp"
#include "adpilot/math/expm.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/default_car.hpp"

using namespace adpilot;

namespace {

constexpr double kTs = 0.083;

double wheelbase() {
  const model::LateralParams car = test::default_car();
  return car.cg_to_front_m + car.cg_to_rear_m;
}

// ‖x_k‖^(1/k) of x_{k+1} = F x_k from a generic start: the spectral radius, measured.
double growth_rate(const Eigen::Matrix4d& f, int steps) {
  Eigen::Vector4d x(1.0, -0.7, 0.4, 0.2);
  double log_norm = 0.0;
  for (int k = 0; k < steps; ++k) {
    x = f * x;
    const double n = x.norm();
    log_norm += std::log(n);
    x /= n;
  }
  return std::exp(log_norm / steps);
}

}  // namespace

TEST_CASE("the kinematic lateral model is the exact ZOH of x1' = v x3, x3' = (v / L) delta") {
  const double l = wheelbase();
  for (double v : {0.1, 0.3, 1.0}) {
    const adp::KinematicModel m = adp::kinematic_lateral_model(l, v, kTs);
    Eigen::Matrix3d c = Eigen::Matrix3d::Zero();  // [[A_c, B_c], [0, 0]] on (x1, x3, δ)
    c(0, 1) = v;
    c(1, 2) = v / l;
    const Eigen::Matrix3d e = math::expm(Eigen::Matrix3d(c * kTs));
    CHECK((m.a - e.topLeftCorner<2, 2>()).norm() < 1e-14);
    CHECK((m.b - e.topRightCorner<2, 1>()).norm() < 1e-14);
  }
}

TEST_CASE("the kinematic gain is the DARE's: Algorithm 1 from another stabilising gain agrees") {
  const adp::KinematicModel m = adp::kinematic_lateral_model(wheelbase(), 0.3, kTs);
  const Eigen::RowVector2d k = adp::kinematic_lqr_gain(m, 1.0, 1.0, 1.0);
  const Eigen::MatrixXd a = m.a, b = m.b, q = Eigen::Matrix2d::Identity();
  Eigen::MatrixXd r(1, 1);
  r(0, 0) = 1.0;
  // A different start for Hewer's iteration: the gain scaled by 1.3 (checked stabilising).
  const Eigen::MatrixXd start = 1.3 * k;
  REQUIRE(math::spectral_radius(a - b * start) < 1.0);
  math::PolicyIterationOptions o;
  o.max_iterations = 200;
  o.epsilon = 1e-12;
  const math::PolicyIterationResult pi = math::policy_iteration(a, b, q, r, start, o);
  REQUIRE(pi.converged);
  CHECK((pi.k - Eigen::MatrixXd(k)).norm() / k.norm() < 1e-9);
  CHECK(math::dare_residual(a, b, q, r, pi.p) < 1e-9 * pi.p.norm());
}

TEST_CASE(
    "K0 from the kinematic model stabilises the full model with margin where the report's does "
    "not") {
  model::LateralParams car = test::default_car();
  car.sample_time_s = kTs;
  const Eigen::RowVector4d k0 = adp::kinematic_initial_gain(wheelbase(), 0.3, kTs, 1, 1, 1);
  CHECK(k0(1) == 0.0);
  CHECK(k0(3) == 0.0);
  for (double v : {0.1, 0.2, 0.3, 0.5, 0.7, 1.0}) {
    INFO("v = " << v << " m/s");
    car.speed_mps = v;
    const model::LateralModel m = model::zoh_lateral_model(car);
    const Eigen::Matrix4d f = m.a - m.b * k0;
    const double rho = math::spectral_radius(f);
    CHECK(rho == Approx(growth_rate(f, 20000)).margin(1e-3));
    CHECK(rho < 0.995);  // the learned-gain gate's margin
    const Eigen::Matrix4d f_report = m.a - m.b * adp::report_table2_k0();
    CHECK(math::spectral_radius(f_report) > 0.9995);  // the report's K0: barely stable here
  }
}

TEST_CASE("the kinematic gain refuses a non-positive wheelbase, speed, sample time or weight") {
  CHECK_THROWS_AS(adp::kinematic_lateral_model(0.0, 0.3, kTs), std::invalid_argument);
  CHECK_THROWS_AS(adp::kinematic_lateral_model(0.3, -1.0, kTs), std::invalid_argument);
  CHECK_THROWS_AS(adp::kinematic_lateral_model(0.3, 0.3, 0.0), std::invalid_argument);
  const adp::KinematicModel m = adp::kinematic_lateral_model(0.3, 0.3, kTs);
  CHECK_THROWS_AS(adp::kinematic_lqr_gain(m, 0.0, 1.0, 1.0), std::invalid_argument);
  CHECK_THROWS_AS(adp::kinematic_lqr_gain(m, 1.0, 1.0, 0.0), std::invalid_argument);
}
