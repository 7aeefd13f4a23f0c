// One speed bin's learning unit: Algorithm 2 on exact transitions of the bin's nominal model
// returns the model-based optimum (Algorithm 1) and is installed; data that cannot give a gain
// are refused, and after kMaxAttempts refusals the bin stops collecting.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/control/bin_learning.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/daemon_config.hpp"

namespace {

using namespace adpilot;
using control::BinLearning;
using control::LearnPhase;

control::Config shipped_config() {
  return runtime::control_config(
      runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml"));
}

std::vector<double> k0_of(const control::Config& c) {
  return std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4);
}

}  // namespace

TEST_CASE("a bin learns K* from exact transitions of its nominal model and installs it") {
  const control::Config c = shipped_config();
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  const int bin = 0;
  BinLearning unit(c, bin, false);
  REQUIRE(unit.collecting());
  REQUIRE(unit.status().phase == LearnPhase::kExploring);

  model::LateralParams car = c.vehicle;
  car.speed_mps = control::bin_design_speed(c.control, bin);
  const model::LateralModel m = model::zoh_lateral_model(car);
  Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
  q.diagonal() = c.control.q_diag;
  Eigen::MatrixXd r(1, 1);
  r(0, 0) = c.control.r;
  math::PolicyIterationOptions pio;
  pio.max_iterations = 200;
  const Eigen::RowVector4d k_star = math::policy_iteration(m.a, m.b, q, r, c.control.k0, pio).k;

  // u = −K0·x + η on the model, from a small offset (Algorithm 2, step 1).
  const adp::SumOfSinusoids eta(c.control.exploration, c.control.sample_time_s, 1);
  Eigen::Vector4d x(0.05, 0.0, 0.02, 0.0);
  bool enough = false;
  int k = 0;
  while (!enough) {
    REQUIRE(k < 10 * c.control.learning_samples);
    const double u = -(c.control.k0 * x)(0, 0) + eta.value(0, k++);
    const Eigen::Vector4d next = m.a * x + m.b * u;
    enough = unit.add_transition(x, u, next);
    x = next;
  }
  CHECK(unit.status().samples == c.control.learning_samples);
  const BinLearning::Outcome out = unit.learn(unit.initial_gain(), gains);
  INFO(unit.status().message);
  REQUIRE(out.accepted);
  CHECK(out.finished);
  CHECK_FALSE(unit.collecting());
  CHECK(unit.status().phase == LearnPhase::kApplied);
  CHECK((unit.status().k - k_star).norm() / k_star.norm() < 1e-6);
  CHECK(unit.status().closed_loop_rho <= BinLearning::kMaxClosedLoopRho);
  REQUIRE(gains.is_learned(bin));
  for (int i = 0; i < 4; ++i) {
    CHECK(gains.gain_for_bin(bin)[static_cast<std::size_t>(i)] ==
          Approx(k_star(i)).epsilon(1e-6).margin(1e-9));
  }
  CHECK_FALSE(gains.is_learned(1));
}

TEST_CASE("data that cannot give a gain are refused, and after kMaxAttempts the bin gives up") {
  const control::Config c = shipped_config();
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  BinLearning unit(c, 1, false);
  for (int attempt = 1; attempt <= BinLearning::kMaxAttempts; ++attempt) {
    REQUIRE(unit.collecting());
    // No excitation at all: the regression (16) has rank 0.
    bool enough = false;
    while (!enough) {
      enough = unit.add_transition(Eigen::Vector4d::Zero(), 0.0, Eigen::Vector4d::Zero());
    }
    const BinLearning::Outcome out = unit.learn(unit.initial_gain(), gains);
    CHECK_FALSE(out.accepted);
    CHECK(unit.status().attempts == attempt);
    CHECK(unit.status().samples == 0);  // cleared: the bin collects again
    CHECK(out.finished == (attempt == BinLearning::kMaxAttempts));
  }
  CHECK(unit.status().phase == LearnPhase::kFailed);
  CHECK_FALSE(unit.collecting());
  CHECK_FALSE(gains.is_learned(1));
}

TEST_CASE("a bin whose gain is in the file, or with learning off, never collects") {
  control::Config c = shipped_config();
  CHECK_FALSE(BinLearning(c, 0, true).collecting());
  CHECK(BinLearning(c, 0, true).status().phase == LearnPhase::kApplied);
  c.control.learn = false;
  CHECK_FALSE(BinLearning(c, 0, false).collecting());
  CHECK(BinLearning(c, 0, false).status().phase == LearnPhase::kIdle);
}
