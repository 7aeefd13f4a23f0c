// Fig. 29: re-learning after friction changes. Checks the projected solve of (74) against the
// plain least squares where both apply, that on-the-fly data fail the full-rank test only in the
// Φ_V block, that with relearning_options every change is re-learned on two seeds (2024 and 1;
// the sweep over 1, 3, 7, 2024, 42 is in the report, each seed costs a training and a 90 s run,
// so the test keeps two, one of them a seed that failed with the running-controller collection)
// and beats the fixed (never re-learned) controller driven from the same state, and that a
// re-learned controller failing its trial is reverted.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>

#include "adpilot/experiments/follow_simulation.hpp"

using namespace adpilot;
using namespace adpilot::follow;
using namespace adpilot::experiments;

namespace {

struct FrictionTrained {
  TrainingOptions options;  // the report's training (§2.5.1), seed 2024
  TrainingData data;
  PolicyIterationResult pi;
};

const FrictionTrained& trained() {
  static const FrictionTrained t = [] {
    FrictionTrained r;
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
  const FrictionTrained& t = trained();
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
  const FrictionTrained& t = trained();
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
}

TEST_CASE("friction re-learning (Fig. 29) re-learns every change on several seeds",
          "[follow][friction]") {
  // relearning_options: Algorithm 6 phase two with α_1 = the feedback linearisation
  // (k = 2 1/s), ψ at half the training amplitude. Seed 1 with the running controller driving the
  // collection does not converge at the first change and is reverted at the other two (see the
  // revert test).
  const LeaderTrack leader(circle_path(50.0, 50.0, 100.0), SpeedProfile{20.0});
  const RunOptions o = friction_run();
  // Measured J re-learned vs fixed from the same state (changes 1, 2, 3):
  // seed 2024: 1.02/59.0, 2.28/60.4, 1.29/57.9; seed 1: 0.38/12.0, 0.51/10.6, 0.63/8.16;
  // 12–14 iterations.
  for (const std::uint64_t seed : {std::uint64_t{2024}, std::uint64_t{1}}) {
    TrainingOptions t;
    t.seed = seed;
    const TrainingData data = collect_training_data(t);
    REQUIRE(data.ok);
    const PolicyIterationResult pi0 = learn_policy(data.policy_data, PolicyIterationOptions{});
    REQUIRE(pi0.ok);
    const FollowerController learned(data.feedforward.model, t.spacing, pi0.mu);
    // Seed 2024 with the projected solve (as adpilot follow), seed 1 with the report's plain
    // full-rank solve of (74): with this collection Assumption 2 (73) holds on all of Θ_i.
    PolicyIterationOptions pio;
    if (seed == 2024) {
      pio.value_svd_threshold = 1e-10;
      pio.policy_svd_threshold = 1e-6;
    }
    const FrictionResult r = run_friction(leader, learned, relearning_options(t), pio, o);
    REQUIRE(r.ok);
    REQUIRE(r.segments.size() == 3);
    for (const FrictionSegment& s : r.segments) {
      INFO("seed " << seed << ", segment from " << s.start_s << " s (mu x " << s.friction_scale
                   << "): " << s.relearn_message << "; J re-learned " << s.after_update.cost
                   << ", fixed from the same state " << s.same_start_fixed.cost << ", final |z| "
                   << s.after_update.final_error.head<2>().norm() << " vs "
                   << s.same_start_fixed.final_error.head<2>().norm() << "; value rank "
                   << s.value_rank << ", policy rank " << s.policy_rank);
      // Re-learned 10.5 s after the change (0.5 s phase one + 10 s phase two) and replaced.
      CHECK(s.relearned_at_s == Approx(s.start_s + 10.5).margin(1e-6));
      CHECK(s.relearn_message.empty());
      CHECK(s.converged);
      CHECK(s.iterations < 30);
      CHECK(s.reverted_at_s < 0.0);  // passed its trial
      if (seed == 2024) {
        // Measured value rank 140, 139, 137 of 140 and policy rank 86 of 86 (the running-
        // controller collection: 128 and ~75).
        CHECK(s.value_rank >= kFeatureValue - 4);
        CHECK(s.policy_rank == 2 * kFeatureAlpha);
      } else {
        CHECK(s.rank == s.unknowns);  // (73) on all of Θ_1
      }
      // Independent reference: the fixed initial controller from the same state (the end of the
      // collection, metres off the lane) over the same window.
      CHECK(s.after_update.cost < 0.2 * s.same_start_fixed.cost);
      CHECK(s.after_update.final_error.head<2>().norm() <
            0.1 * s.same_start_fixed.final_error.head<2>().norm());
      CHECK(s.after_update.final_error.head<2>().norm() < 0.02);
      // The collection's excursion stays below the training's 3.2 m start offset (measured at
      // most 1.74 m; 3.9 m with the training's k = 0.5 1/s).
      CHECK(s.after_update.max_abs_z < 2.0);
    }
  }
}

TEST_CASE("a re-learned controller that fails its trial is reverted (seed 1)",
          "[follow][friction]") {
  // With seed 1 and the running controller driving the collection (TrainingOptions default,
  // Behaviour::running) the on-the-fly data give policies that leave the lane within ~2 s
  // (the first change does not converge and is kept). The run must survive on the previous
  // controller and end near the lane again.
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
      CHECK(s.trial_limit_z_m >= o.revert_z_m);
      CHECK(s.trial_limit_z_m < o.revert_z_m + 0.5);                // from the lane: |z| ≈ 0.2 m
      CHECK(s.after_update.max_abs_z <= s.trial_limit_z_m + 0.01);  // caught at the limit
    }
    CHECK(s.after_update.final_error.head<2>().norm() < 0.5);  // back near the lane
  }
  CHECK(reverted >= 1);
}
