// The learning study (experiments/learning_study.hpp), a small fixed-seed version of `adpilot
// study learning`: the daemon's learning path from ±2 cm fixes and the gyro. Truth: K* and the
// closed loop of the simulated car's own model (Algorithm 1 and the spectral radius, computed
// here independently of the study's report), and the bar from 100 samples (≥ 19/20
// accepted, median ≤ 1 %, max ≤ 5 %, none destabilising) on these seeds.
#include <catch2/catch.hpp>

#include <algorithm>
#include <vector>

#include "adpilot/experiments/learning_study.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "support/files.hpp"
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
    Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
    q.diagonal() = base.control.q_diag;
    Eigen::MatrixXd rr(1, 1);
    rr(0, 0) = base.control.r;
    math::PolicyIterationOptions pio;
    pio.max_iterations = 200;
    const Eigen::MatrixXd ks = math::policy_iteration(m.a, m.b, q, rr, base.control.k0, pio).k;
    // The study's error is that of the gain the daemon installed; its ρ, that gain on the model.
    CHECK(run.error < 0.05);
    CHECK(run.rho < 1.0);
    CHECK_FALSE(run.destabilising);
    const double rho_k_star = math::spectral_radius(m.a - m.b * ks);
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
