// The learning study (experiments/learning_study.hpp), a small fixed-seed version of `adpilot
// study learning`: the daemon's learning path from ±2 cm fixes and the gyro. Truth: K* and the
// closed loop of the simulated car's own model (Algorithm 1 and the spectral radius, computed
// here independently of the study's report), and the bar from 100 samples (≥ 19/20
// accepted, median ≤ 1 %, max ≤ 5 %, none destabilising) on these seeds.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/experiments/learning_study.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/sim_effects.hpp"
#include "support/files.hpp"
#include "support/k_star.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot;

TEST_CASE("the learning study learns K* from the car's sensors on every seed and checks it") {
  const runtime::DaemonConfig base = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  test::TempDir dir;
  experiments::LearningStudyOptions o;
  o.seeds = 4;
  o.first_seed = 1;
  o.work_dir = dir.path();
  const experiments::LearningStudyResult r = experiments::run_learning_study(base, o);
  REQUIRE(r.runs.size() == 4);
  int accepted = 0;
  std::vector<double> errors;
  for (const experiments::LearningStudyRun& run : r.runs) {
    INFO("seed " << run.seed << ": " << run.outcome);
    CHECK(run.accepted);
    CHECK(run.attempts == 1);
    // K* of the simulated car at the speed it learned at, by Algorithm 1 from K0.
    model::LateralParams car = base.vehicle;
    car.speed_mps = run.speed_mps;
    const model::LateralModel m = model::zoh_lateral_model(car);
    const Eigen::RowVector4d ks = test::model_k_star(
        base.vehicle, run.speed_mps, base.control.q_diag, base.control.r, base.control.k0);
    // The study's error is that of the gain the daemon installed; its ρ, that gain on the model.
    CHECK(run.error < 0.05);
    CHECK(run.rho < 1.0);
    CHECK_FALSE(run.destabilising);
    const double rho_k_star = math::spectral_radius(Eigen::MatrixXd(m.a - m.b * ks));
    CHECK(run.rho == Approx(rho_k_star).margin(0.01));  // within 5 % of K*: nearly its loop
    accepted += run.accepted ? 1 : 0;
    errors.push_back(run.error);
  }
  CHECK(r.accepted == accepted);
  CHECK(r.refused == 4 - accepted);
  CHECK(r.destabilising == 0);
  std::sort(errors.begin(), errors.end());
  CHECK(r.median_error == Approx(0.5 * (errors[1] + errors[2])));
  CHECK(r.max_error == errors.back());
  CHECK(r.median_error < 0.01);
}

TEST_CASE("the learning study refuses options out of range") {
  const runtime::DaemonConfig base = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  experiments::LearningStudyOptions o;
  o.work_dir = "/nonexistent";
  o.seeds = 0;
  CHECK_THROWS_AS(experiments::run_learning_study(base, o), std::invalid_argument);
  o.seeds = 1;
  o.samples = 5;
  CHECK_THROWS_AS(experiments::run_learning_study(base, o), std::invalid_argument);
  runtime::DaemonConfig car = runtime::load_daemon_config(test::config_dir() + "/adpilot.yaml");
  o.samples = 100;
  CHECK_THROWS_AS(experiments::run_learning_study(car, o), std::invalid_argument);  // no sim:
}

TEST_CASE("with the realistic simulated car no accepted gain destabilises its servo-lag loop") {
  const runtime::DaemonConfig base = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  test::TempDir dir;
  experiments::LearningStudyOptions o;
  o.seeds = 1;         // seed 1 learns (measured: 0.18 % from K_best, 7.3 % from the lag-free K*)
  o.realistic = true;  // with the servo's τ in the model (the study's default for the set)
  o.work_dir = dir.path();
  const experiments::LearningStudyResult r = experiments::run_learning_study(base, o);
  REQUIRE(r.runs.size() == 1);
  const experiments::LearningStudyRun& run = r.runs[0];
  INFO(run.outcome);
  REQUIRE(run.accepted);
  CHECK(r.destabilising == 0);
  // The model with the servo learns the realistic car's own best 4-entry gain (the bar: ≤ 5 %);
  // without the servo in the model it was 12.6 % off (session 10's figure).
  CHECK(run.error_best < 0.01);
  // Second method for the study's ρ: the sampled loop of ẋ = A_c x + B_c δ, δ̇ = (u − δ)/τ with
  // u = −K x held over t_s, built column by column with RK4 (2000 substeps) instead of expm,
  // for the gain the daemon installed (its gain file, kept in the run's folder).
  const std::string gains = dir.path() + "/seed-1/gains.txt";
  std::ifstream f(gains);
  REQUIRE(f.good());
  std::string line, row;
  while (std::getline(f, line)) {
    if (line.rfind("bin.0=", 0) == 0) {
      row = line.substr(6);
    }
  }
  REQUIRE_FALSE(row.empty());
  Eigen::RowVector4d k;
  std::stringstream ss(row);
  for (int i = 0; i < 4; ++i) {
    std::string cell;
    REQUIRE(std::getline(ss, cell, ','));
    k(i) = std::stod(cell);
  }
  model::LateralParams car = base.vehicle;
  car.speed_mps = run.speed_mps;
  const model::LateralModel mc = model::continuous_lateral_model(car);
  const double tau = runtime::realistic::kServoTimeConstantS;
  const double ts = base.control.sample_time_s;
  auto deriv = [&](const Eigen::Matrix<double, 5, 1>& s, double u) {
    Eigen::Matrix<double, 5, 1> d;
    d.head<4>() = mc.a * s.head<4>() + mc.b * s(4);
    d(4) = (u - s(4)) / tau;
    return d;
  };
  Eigen::Matrix<double, 5, 5> f_loop;
  for (int col = 0; col < 5; ++col) {
    Eigen::Matrix<double, 5, 1> s = Eigen::Matrix<double, 5, 1>::Unit(col);
    const double u = -(k * s.head<4>())(0, 0);  // held over the period
    const int n = 2000;
    const double h = ts / n;
    for (int i = 0; i < n; ++i) {
      const auto k1 = deriv(s, u), k2 = deriv(s + 0.5 * h * k1, u), k3 = deriv(s + 0.5 * h * k2, u),
                 k4 = deriv(s + h * k3, u);
      s += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    f_loop.col(col) = s;
  }
  const double rho = math::spectral_radius(Eigen::MatrixXd(f_loop));
  CHECK(run.rho == Approx(rho).margin(1e-9));
  CHECK(rho < 1.0);
  // Second method for the study's cost: the same RK4 loop run from each unit x0 (servo at rest)
  // until it has decayed, summing xᵀQx + uᵀRu per step, instead of the Lyapunov equation.
  runtime::DaemonConfig judged = base;
  judged.sim->effects = runtime::realistic::realistic_effects();
  double summed = 0.0;
  for (int i = 0; i < 4; ++i) {
    Eigen::Matrix<double, 5, 1> s = Eigen::Matrix<double, 5, 1>::Unit(i);
    for (int step = 0; step < 4000; ++step) {
      const Eigen::Vector4d x = s.head<4>();
      const double u = -(k * x)(0, 0);
      summed += x.dot(base.control.q_diag.asDiagonal() * x) + base.control.r * u * u;
      s = f_loop * s;
    }
  }
  const double j = experiments::closed_loop_cost(judged, run.speed_mps, k);
  CHECK(j == Approx(summed).epsilon(1e-6));
  // K_best is a minimum of that cost: no better along any axis, better than K* of the linear
  // model, and the learned gain's excess is the study's.
  int iterations = 0;
  const Eigen::RowVector4d best = experiments::best_gain(judged, run.speed_mps, &iterations);
  const double j_best = experiments::closed_loop_cost(judged, run.speed_mps, best);
  INFO("K_best " << best << " (" << iterations << " Newton steps), J " << j_best);
  for (int i = 0; i < 4; ++i) {
    for (const double d : {-1e-3, 1e-3}) {
      Eigen::RowVector4d moved = best;
      moved(i) += d;
      CHECK(experiments::closed_loop_cost(judged, run.speed_mps, moved) > j_best);
    }
  }
  const Eigen::RowVector4d ks = test::model_k_star(base.vehicle, run.speed_mps, base.control.q_diag,
                                                   base.control.r, base.control.k0);
  CHECK(j_best < experiments::closed_loop_cost(judged, run.speed_mps, ks));
  CHECK(run.cost_excess == Approx(j / j_best - 1.0).margin(1e-12));
  CHECK(run.cost_excess >= 0.0);
  CHECK(run.cost_excess < 0.01);  // measured: 0.058 % (the gain itself is 12.6 % from K_best)
}

TEST_CASE("without a servo lag the study's best gain is K* and its cost is the trace of P*") {
  // Independent truth: Algorithm 1's K* and P* of the linear model. The LQR gain minimises P in
  // the matrix sense, so it minimises every trace: the numerical minimum must find it.
  const runtime::DaemonConfig base = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  REQUIRE_FALSE(base.sim->effects.servo_time_constant_s > 0.0);
  const double speed = 0.29;
  model::LateralParams car = base.vehicle;
  car.speed_mps = speed;
  car.sample_time_s = base.control.sample_time_s;
  const model::LateralModel m = model::zoh_lateral_model(car);
  math::PolicyIterationOptions pio;
  pio.epsilon = 1e-13;
  pio.max_iterations = 200;
  const math::PolicyIterationResult pi =
      math::policy_iteration(m.a, m.b, Eigen::MatrixXd(base.control.q_diag.asDiagonal()),
                             Eigen::MatrixXd::Constant(1, 1, base.control.r), base.control.k0, pio);
  const Eigen::RowVector4d ks(pi.k);
  CHECK(experiments::closed_loop_cost(base, speed, ks) == Approx(pi.p.trace()).epsilon(1e-10));
  const Eigen::RowVector4d best = experiments::best_gain(base, speed);
  CHECK((best - ks).norm() / ks.norm() < 1e-6);
  // A gain that does not stabilise the car has no finite cost.
  CHECK(std::isinf(experiments::closed_loop_cost(base, speed, Eigen::RowVector4d(-1, 0, 0, 0))));
}
