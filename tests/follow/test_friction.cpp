// Fig. 29: re-learning after friction changes. Checks the projected solve of (74) against the
// plain least squares where both apply, that on-the-fly data fail the full-rank test only in the
// Φ_V block, that the re-learned controllers beat the fixed (never re-learned) controller driven
// from the same state on the same seeded run, and that a re-learned controller failing its trial
// is reverted.
#include <catch2/catch.hpp>
#include <cmath>

#include "adpilot/follow/simulation.hpp"

using namespace adpilot;
using namespace adpilot::follow;

namespace {

struct Trained {
  TrainingOptions options;  // the report's training (§2.5.1), seed 2024
  TrainingData data;
  PolicyIterationResult pi;
};

const Trained& trained() {
  static const Trained t = [] {
    Trained r;
    r.data = collect_training_data(r.options);
    PolicyIterationOptions pio;  // Q = 10 I6, R = I2, the report's Φ_α with its constant
    r.pi = learn_policy(r.data.policy_data, pio);
    return r;
  }();
  return t;
}

RunOptions friction_run() {
  RunOptions o;  // as `adpilot follow --scenario friction`
  o.duration_s = 90.0;
  o.step_s = 0.0005;
  o.friction_schedule = {{0.0, 0.9}, {30.0, 0.7}, {60.0, 0.5}};
  return o;
}

}  // namespace

TEST_CASE("projected solve of (74) equals the full least squares on full-rank data",
          "[follow][friction]") {
  // Second method on the same data: where Θ_i has full rank, variable projection with tiny
  // thresholds is the same least-squares problem, so μ̂ must agree to rounding.
  const Trained& t = trained();
  REQUIRE(t.data.ok);
  REQUIRE(t.pi.ok);
  REQUIRE(t.pi.converged);
  PolicyIterationOptions pio;
  pio.value_svd_threshold = 1e-12;
  const PolicyIterationResult p = learn_policy(t.data.policy_data, pio);
  REQUIRE(p.ok);
  CHECK(p.converged);
  CHECK(p.value_rank == kFeatureValue);
  CHECK(p.policy_rank == 2 * kFeatureAlpha);
  CHECK(p.iterations == t.pi.iterations);
  INFO("|mu| " << t.pi.mu.norm() << ", |mu_projected - mu| " << (p.mu - t.pi.mu).norm());
  CHECK((p.mu - t.pi.mu).norm() < 1e-6 * t.pi.mu.norm());

  PolicyIterationOptions bad;
  bad.policy_svd_threshold = 1e-6;  // without the projected solve
  CHECK(validate(bad).find("value_svd_threshold") != std::string::npos);
  bad.value_svd_threshold = 1.5;
  CHECK(!validate(bad).empty());
}

TEST_CASE("friction re-learning (Fig. 29) replaces the controller and lowers the cost",
          "[follow][friction]") {
  const Trained& t = trained();
  REQUIRE(t.pi.ok);
  const FollowerController learned(t.data.feedforward.model, t.options.spacing, t.pi.mu);
  const LeaderTrack leader(circle_path(50.0, 50.0, 100.0), SpeedProfile{20.0});
  const RunOptions o = friction_run();

  SECTION("the report's full-rank test keeps the controller: Φ_V is unexcited on the fly") {
    PolicyIterationOptions full;  // value_svd_threshold = 0: Assumption 2 on all of Θ_i
    const FrictionResult r = run_friction(leader, learned, t.options, full, o);
    REQUIRE(r.ok);
    REQUIRE(r.segments.size() == 3);
    for (const FrictionSegment& s : r.segments) {
      INFO("segment from " << s.start_s << " s: " << s.relearn_message);
      CHECK(s.rank < s.unknowns);
      CHECK(s.relearn_message.find("Assumption 2") != std::string::npos);
    }
  }

  SECTION("with the projected solve every change is re-learned and helps") {
    PolicyIterationOptions pio;  // as adpilot follow
    pio.value_svd_threshold = 1e-10;
    pio.policy_svd_threshold = 1e-6;
    const FrictionResult r = run_friction(leader, learned, t.options, pio, o);
    REQUIRE(r.ok);
    REQUIRE(r.segments.size() == 3);
    for (const FrictionSegment& s : r.segments) {
      INFO("segment from " << s.start_s << " s (mu x " << s.friction_scale
                           << "): " << s.relearn_message << "; J re-learned " << s.after_update.cost
                           << ", fixed from the same state " << s.same_start_fixed.cost
                           << ", fixed car " << s.same_window_no_update.cost << "; value rank "
                           << s.value_rank << ", policy rank " << s.policy_rank);
      // Re-learned 10.5 s after the change (0.5 s phase one + 10 s phase two) and replaced.
      CHECK(s.relearned_at_s == Approx(s.start_s + 10.5).margin(1e-6));
      CHECK(s.relearn_message.empty());
      CHECK(s.converged);
      CHECK(s.reverted_at_s < 0.0);  // passed its trial
      // The deficiency is in Φ_V only; the μ problem keeps most of its directions.
      CHECK(s.value_rank < kFeatureValue);
      CHECK(s.policy_rank > kFeatureAlpha);
      // Independent reference: the fixed initial controller from the same state over the same
      // window (measured: 3.05 vs 61.5, 3.02 vs 60.7, 1.08 vs 58.7).
      CHECK(s.after_update.cost < 0.2 * s.same_start_fixed.cost);
      CHECK(s.after_update.final_error.head<2>().norm() <
            0.1 * s.same_start_fixed.final_error.head<2>().norm());
      CHECK(s.after_update.final_error.head<2>().norm() < 0.05);
    }
  }
}

TEST_CASE("a re-learned controller that fails its trial is reverted (seed 1)",
          "[follow][friction]") {
  // With seed 1 the on-the-fly data give policies that leave the lane within ~2 s (measured:
  // reverted at 42.1 s and 75.6 s; the first change does not converge and is kept). The run must
  // survive on the previous controller and end near the lane again.
  TrainingOptions t;
  t.seed = 1;
  const TrainingData data = collect_training_data(t);
  REQUIRE(data.ok);
  const PolicyIterationResult pi0 = learn_policy(data.policy_data, PolicyIterationOptions{});
  REQUIRE(pi0.ok);
  const FollowerController learned(data.feedforward.model, t.spacing, pi0.mu);
  const LeaderTrack leader(circle_path(50.0, 50.0, 100.0), SpeedProfile{20.0});
  PolicyIterationOptions pio;
  pio.value_svd_threshold = 1e-10;
  pio.policy_svd_threshold = 1e-6;
  const RunOptions o = friction_run();
  const FrictionResult r = run_friction(leader, learned, t, pio, o);
  REQUIRE(r.ok);
  REQUIRE(r.segments.size() == 3);
  int reverted = 0;
  for (const FrictionSegment& s : r.segments) {
    INFO("segment from " << s.start_s << " s: " << s.relearn_message);
    if (s.reverted_at_s >= 0.0) {
      ++reverted;
      CHECK(s.reverted_at_s > s.relearned_at_s);
      CHECK(s.relearn_message.find("reverted") != std::string::npos);
      CHECK(s.after_update.max_abs_z <= o.revert_z_m + 0.01);  // caught at the limit
    }
    CHECK(s.after_update.final_error.head<2>().norm() < 0.5);  // back near the lane
  }
  CHECK(reverted >= 1);
}
