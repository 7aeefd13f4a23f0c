// The simulated lane-change experiment: learns K* and the learned K lowers the cost.
#include <catch2/catch.hpp>

#include "adpilot/experiments/lane_change.hpp"
#include "adpilot/experiments/lane_change_config.hpp"
#include "adpilot/math/lqr.hpp"

using namespace adpilot;

namespace {
experiments::LaneChangeConfig shipped() {
  return experiments::load_lane_change_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
}
}  // namespace

TEST_CASE("The shipped experiment learns the simulated car's K* and lowers the cost") {
  const auto r = experiments::run_lane_change(shipped());
  REQUIRE(r.status == adp::LearnStatus::kOk);
  CHECK(r.converged);
  CHECK(r.relative_error < 1e-8);
  CHECK(r.spectral_radius_learned < r.spectral_radius_k0);
  // K* minimises the infinite-horizon cost: the learned K reaches it, K0 is far above.
  CHECK(r.cost_infinite_learned == Approx(r.cost_infinite_star).epsilon(1e-9));
  CHECK(r.cost_infinite_k0 > 10 * r.cost_infinite_star);
  CHECK(r.cost_learned < r.cost_k0);
  // The learned test run changes lane: x1 from one lane width to (nearly) zero.
  CHECK(r.test_learned.x.front()(0) == 0.3);
  CHECK(std::abs(r.test_learned.x.back()(0)) < 0.01);
  CHECK(r.training.u.size() == 100);
}

TEST_CASE("The Euler form is available, and a K0 that does not stabilise is refused") {
  auto c = shipped();
  c.discretisation = model::Discretisation::kEuler;
  const auto r = experiments::run_lane_change(c);
  CHECK(r.status == adp::LearnStatus::kOk);
  CHECK(r.relative_error < 1e-8);
  c = shipped();
  c.k0 = -c.k0;
  CHECK_THROWS_AS(experiments::run_lane_change(c), std::invalid_argument);
}

TEST_CASE("Without exploration the experiment reports the rank failure and keeps K0") {
  auto c = shipped();
  c.exploration.amplitude = 0.0;
  const auto r = experiments::run_lane_change(c);
  CHECK(r.status == adp::LearnStatus::kInsufficientExcitation);
  CHECK(r.k_learned == r.k0);
}
