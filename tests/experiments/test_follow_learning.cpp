// Phase one (52)–(61), phase two (66)–(75) and the closed-loop scenarios of Algorithm 6, checked
// against the model: the steady-state circle solution (38) of the single-track model, the cost J
// of the initial controller, and the ℓ2 string-stability condition (79). Seeded and deterministic.
#include <catch2/catch.hpp>
#include <cmath>

#include "adpilot/experiments/follow_simulation.hpp"
#include "adpilot/math/random.hpp"

using namespace adpilot;
using namespace adpilot::follow;
using namespace adpilot::experiments;

namespace {

// The report's training (§2.5.1) with our seed. (A shorter one — 3 s of phase-two data, 2 ms
// steps — does not converge: the data then do not excite all 226 weights well enough.)
TrainingOptions short_training() {
  TrainingOptions o;
  o.seed = 2024;
  return o;
}

struct Trained {
  TrainingData data;
  PolicyIterationResult pi;
};

Trained train(const TrainingOptions& o, double q_scale, bool constant) {
  Trained t;
  t.data = collect_training_data(o);
  REQUIRE(t.data.ok);
  PolicyIterationOptions pio;
  pio.q = q_scale * Matrix6d::Identity();
  pio.policy_constant = constant;
  t.pi = learn_policy(t.data.policy_data, pio);
  return t;
}

}  // namespace

TEST_CASE("regressor of (54) times the exact weights is the reduced model (36)",
          "[follow][feedforward]") {
  const auto c = model::reduced_coefficients(model::vehicle_parameters_1());
  const LateralModelEstimate m = LateralModelEstimate::from_coefficients(c);
  Eigen::Matrix<double, kFeedforwardUnknowns, 1> w;
  w << Eigen::Map<const Eigen::VectorXd>(m.wf.data(), 6),
      Eigen::Map<const Eigen::VectorXd>(m.wg.data(), 8);
  math::Random rng(3);
  for (int i = 0; i < 20; ++i) {
    const double v = rng.uniform(2.0, 40.0), w_ = rng.uniform(-1, 1), b = rng.uniform(-0.1, 0.1),
                 d = rng.uniform(-0.2, 0.2);
    const Eigen::Vector2d lhs = feedforward_regressor(v, w_, b, d) * w;
    const Eigen::Vector2d rhs = model::reduced_lateral_derivative(c, v, w_, b, d);
    CHECK((lhs - rhs).norm() < 1e-12 * (1.0 + rhs.norm()));
  }
}

TEST_CASE("phase-one least squares recovers the model from exact-model data",
          "[follow][feedforward]") {
  // Data from (36) itself, integrated by RK4 at varying speed with random steering: (58) must
  // return the coefficients of the Appendix A reconstruction.
  const auto c = model::reduced_coefficients(model::vehicle_parameters_1());
  FeedforwardLearner learner(200);
  math::Random rng(5);
  double v = 8.0, w = 0.1, b = 0.0;
  const double dt = 1e-3;
  for (int k = 0; k < 200; ++k) {
    const double delta = rng.uniform(-0.05, 0.05);
    const double accel = rng.uniform(-2.0, 3.0);
    const Eigen::Vector2d start(w, b);
    FeedforwardRow integral = FeedforwardRow::Zero();
    for (int j = 0; j < 10; ++j) {
      auto f = [&](double vv, double ww, double bb) {
        return model::reduced_lateral_derivative(c, vv, ww, bb, delta);
      };
      const Eigen::Vector2d k1 = f(v, w, b);
      const Eigen::Vector2d k2 =
          f(v + 0.5 * dt * accel, w + 0.5 * dt * k1(0), b + 0.5 * dt * k1(1));
      const Eigen::Vector2d k3 =
          f(v + 0.5 * dt * accel, w + 0.5 * dt * k2(0), b + 0.5 * dt * k2(1));
      const Eigen::Vector2d k4 = f(v + dt * accel, w + dt * k3(0), b + dt * k3(1));
      const Eigen::Vector2d x1 = Eigen::Vector2d(w, b) + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      const FeedforwardRow r0 = feedforward_regressor(v, w, b, delta);
      v += dt * accel;
      w = x1(0);
      b = x1(1);
      integral += 0.5 * dt * (r0 + feedforward_regressor(v, w, b, delta));
    }
    REQUIRE(learner.add_interval(Eigen::Vector2d(w, b) - start, integral));
  }
  const FeedforwardFit fit = learner.solve();
  REQUIRE(fit.ok);
  CHECK(fit.rank == kFeedforwardUnknowns);
  const LateralModelEstimate truth = LateralModelEstimate::from_coefficients(c);
  // Trapezoid on 1 ms substeps, speeds within 8–11 m/s: ω/v, ω, ω/v² are nearly collinear there,
  // which amplifies the quadrature error in W_f (measured 1.4e-3 relative).
  CHECK((fit.model.wf - truth.wf).norm() < 5e-3 * truth.wf.norm());
  CHECK((fit.model.wg - truth.wg).norm() < 1e-3 * truth.wg.norm());
  double steer = 0.0, slip = 0.0, steer_ss = 0.0, slip_ss = 0.0;
  REQUIRE(fit.model.feedforward(20.0, 20.0 / 51.6, &steer, &slip));
  REQUIRE(model::reduced_steady_state(c, 20.0, 20.0 / 51.6, &steer_ss, &slip_ss));
  CHECK(steer == Approx(steer_ss).epsilon(1e-3));
  CHECK(slip == Approx(slip_ss).epsilon(1e-3));
}

TEST_CASE("Algorithm 6 on the circle: feedforward recovers (38), learned J below initial J",
          "[follow][algorithm6]") {
  const TrainingOptions o = short_training();
  const Trained t = train(o, 10.0, true);  // the report's Φ_α (with its constant)
  // Phase one learns at the training start (10 m/s, 0.5 s) and extrapolates to 20 m/s.
  // Independent truth: the steady circle of the ST model, (38) with vehicle 1's coefficients.
  const auto c = model::reduced_coefficients(o.plant.params);
  double steer = 0.0, slip = 0.0, steer_ss = 0.0, slip_ss = 0.0;
  REQUIRE(t.data.feedforward.model.feedforward(20.0, 20.0 / 51.6, &steer, &slip));
  REQUIRE(model::reduced_steady_state(c, 20.0, 20.0 / 51.6, &steer_ss, &slip_ss));
  CHECK(steer == Approx(steer_ss).epsilon(0.02));  // 2 %
  CHECK(slip == Approx(slip_ss).epsilon(0.05));    // 5 %
  CHECK(t.data.feedforward.rank == kFeedforwardUnknowns);

  REQUIRE(t.pi.ok);
  CHECK(t.pi.converged);
  CHECK(t.pi.rank == t.pi.unknowns);
  CHECK(t.pi.iterations <= 40);

  const LeaderTrack leader(circle_path(50.0, 50.0, 51.6), SpeedProfile{20.0});
  RunOptions ro;  // 10 s, follower one lane (3.2 m) inside, Q = 10 I6, R = I2
  ro.step_s = 0.001;
  const RunResult initial = run_platoon(
      leader, FollowerController(t.data.feedforward.model, o.spacing, t.data.initial), ro);
  const RunResult learned =
      run_platoon(leader, FollowerController(t.data.feedforward.model, o.spacing, t.pi.mu), ro);
  REQUIRE(initial.ok);
  REQUIRE(learned.ok);
  INFO("J initial " << initial.followers[0].cost << ", J learned " << learned.followers[0].cost);
  CHECK(learned.followers[0].cost < 0.7 * initial.followers[0].cost);
  // Both bring the 3.2 m lane offset down. The learned policy keeps a steady error of a few
  // decimetres: its constant basis function absorbs approximation error (policy_constant).
  CHECK(learned.followers[0].final_error.head<2>().norm() < 1.0);
  CHECK(initial.followers[0].final_error.head<2>().norm() < 0.5);
}

TEST_CASE("seven-car platoon is l2 string stable for Q = I6", "[follow][platoon]") {
  // Φ_α without its constant (see PolicyIterationOptions::policy_constant): the closed loop's
  // equilibrium is then e = 0 and the norms measure only the propagated disturbance.
  const TrainingOptions o = short_training();
  const Trained t = train(o, 1.0, false);
  REQUIRE(t.pi.ok);
  REQUIRE(t.pi.converged);
  const LeaderTrack leader(circle_path(50.0, 50.0, 51.6), SpeedProfile{20.0});
  RunOptions ro;
  ro.followers = 7;
  ro.duration_s = 20.0;
  ro.step_s = 0.001;
  ro.q = Matrix6d::Identity();
  const RunResult r =
      run_platoon(leader, FollowerController(t.data.feedforward.model, o.spacing, t.pi.mu), ro);
  REQUIRE(r.ok);
  REQUIRE(r.followers.size() == 7);
  for (std::size_t i = 1; i < r.followers.size(); ++i) {
    INFO("vehicle " << i + 1);
    CHECK(r.followers[i].z_norm_l2 <= r.followers[i - 1].z_norm_l2);          // (79), ℓ2
    CHECK(r.followers[i].z_norm_report <= r.followers[i - 1].z_norm_report);  // (79) with (80)
  }
  // The disturbance is the first car's 3.2 m lane offset; the last car sees far less.
  CHECK(r.followers[6].max_abs_z < 0.25 * r.followers[0].max_abs_z);
}

TEST_CASE("controller stays finite as v -> 0 (the report's speed guard)", "[follow][guard]") {
  const auto c = model::reduced_coefficients(model::vehicle_parameters_1());
  const LateralModelEstimate m = LateralModelEstimate::from_coefficients(c);
  PolicyWeights mu;
  math::Random rng(9);
  for (int i = 0; i < mu.size(); ++i)
    mu.data()[i] = rng.uniform(-1.0, 1.0);
  const FollowerController learned(m, SpacingPolicy{}, mu);
  const FollowerController initial(m, SpacingPolicy{}, FeedbackLinearisation{m, 0.5});
  LeaderState l;
  l.x_m = 10.0;
  l.curvature_1pm = 1.0 / 101.6;
  for (const double v_l : {0.0, 1e-9, 0.05, -0.05}) {
    for (const double v_f : {0.0, 0.05, 0.1 + v_l}) {
      l.speed_mps = v_l;
      l.yaw_rate_radps = v_l / 101.6;
      VehicleState f;
      f.speed_mps = v_f;
      f.slip_rad = 0.01;
      for (const FollowerController* ctl : {&learned, &initial}) {
        const ControlOutput out = ctl->compute(l, f);
        INFO("v_L " << v_l << ", v_F " << v_f);
        CHECK(out.ok);
        CHECK(out.u.allFinite());
        CHECK(out.e.allFinite());
      }
    }
  }
  // The guarded feedforward at v_L = 0 equals the one at v_L = 0.1 m/s.
  double s0 = 0, b0 = 0, s1 = 0, b1 = 0;
  REQUIRE(m.feedforward(0.0, 0.0, &s0, &b0));
  REQUIRE(m.feedforward(0.1, 0.0, &s1, &b1));
  CHECK(s0 == s1);
  CHECK(b0 == b1);
}

TEST_CASE("bad inputs are rejected with a reason", "[follow][errors]") {
  const auto c = model::reduced_coefficients(model::vehicle_parameters_1());
  const LateralModelEstimate m = LateralModelEstimate::from_coefficients(c);
  const FollowerController ctl(m, SpacingPolicy{}, FeedbackLinearisation{m, 0.5});
  LeaderState l;
  l.speed_mps = 20.0;
  VehicleState f;
  f.speed_mps = 20.0;
  l.x_m = std::nan("");
  ControlOutput out = ctl.compute(l, f);
  CHECK_FALSE(out.ok);
  CHECK(out.u.isZero());
  l.x_m = 0.0;
  l.curvature_1pm = std::numeric_limits<double>::infinity();
  CHECK_FALSE(ctl.compute(l, f).ok);
  l.curvature_1pm = 0.0;
  f.yaw_rate_radps = std::nan("");
  CHECK_FALSE(ctl.compute(l, f).ok);
  // A feedforward model whose ĝ is singular.
  const FollowerController zero(LateralModelEstimate{}, SpacingPolicy{},
                                FeedbackLinearisation{m, 0.5});
  f.yaw_rate_radps = 0.0;
  CHECK_FALSE(zero.compute(l, f).ok);

  CHECK_THROWS_AS(FollowerController(m, SpacingPolicy{5.0, 0.0}, FeedbackLinearisation{m, 0.5}),
                  std::invalid_argument);
  CHECK_THROWS_AS(FollowerController(m, SpacingPolicy{}, FeedbackLinearisation{m, -1.0}),
                  std::invalid_argument);
  PolicyWeights nan_mu = PolicyWeights::Zero();
  nan_mu(3, 1) = std::nan("");
  CHECK_THROWS_AS(FollowerController(m, SpacingPolicy{}, nan_mu), std::invalid_argument);

  FeedforwardLearner ff(10);
  CHECK_FALSE(ff.add_interval(Eigen::Vector2d(std::nan(""), 0.0), FeedforwardRow::Zero()));
  CHECK_FALSE(ff.solve().ok);  // no data
  CHECK_THROWS_AS(FeedforwardLearner(0), std::invalid_argument);

  PolicyIterationData few(10);
  PolicyIntervalAccumulator acc;
  acc.begin(FeatureValue::Zero());
  REQUIRE(few.add_interval(acc, FeatureValue::Ones()));
  PolicyIterationOptions pio;
  PolicyIterationResult r = learn_policy(few, pio);
  CHECK_FALSE(r.ok);
  CHECK(r.message.find("at least") != std::string::npos);
  pio.q(0, 0) = -1.0;
  r = learn_policy(few, pio);
  CHECK_FALSE(r.ok);
  CHECK(r.message.find("Q") != std::string::npos);
  pio = PolicyIterationOptions{};
  pio.r(0, 1) = 0.5;  // not symmetric
  CHECK(validate(pio).find("R") != std::string::npos);
  CHECK_FALSE(few.add_interval(acc, FeatureValue::Constant(std::nan(""))));

  TrainingOptions t;
  t.interval_s = 0.0105;  // not a whole number of 1 ms steps
  CHECK(validate(t).find("whole number") != std::string::npos);
  CHECK_FALSE(collect_training_data(t).ok);
  t = TrainingOptions{};
  t.spacing.headway_s = 0.0;
  CHECK(!validate(t).empty());
  CHECK_THROWS_AS(SumOfSines(Eigen::Vector2d(1, 1), 0, 250.0, 1), std::invalid_argument);
  VehicleState bad;
  bad.speed_mps = std::nan("");
  CHECK_THROWS_AS(FollowerPlant(PlantOptions{}, bad), std::invalid_argument);
  RunOptions ro;
  ro.followers = 0;
  const LeaderTrack leader(circle_path(0, 0, 50.0), SpeedProfile{20.0});
  CHECK_FALSE(run_platoon(leader, ctl, ro).ok);
}

TEST_CASE("exploration (77) is seeded and has the stated amplitude", "[follow][exploration]") {
  const SumOfSines a(Eigen::Vector2d(0.1, 0.001), 500, 250.0, 42);
  const SumOfSines b(Eigen::Vector2d(0.1, 0.001), 500, 250.0, 42);
  const SumOfSines c(Eigen::Vector2d(0.1, 0.001), 500, 250.0, 43);
  CHECK(a(0.0).isZero());  // every term is sin(0)
  double ms = 0.0;
  for (int k = 1; k <= 2000; ++k) {
    const double t = 0.01 * k;
    CHECK(a(t) == b(t));
    ms += a(t)(0) * a(t)(0);
  }
  CHECK(a(1.234) != c(1.234));
  // Sum of N unit sines with distinct frequencies: mean square ≈ N/2, so RMS ≈ c1·√250.
  CHECK(std::sqrt(ms / 2000) == Approx(0.1 * std::sqrt(250.0)).epsilon(0.15));
}
