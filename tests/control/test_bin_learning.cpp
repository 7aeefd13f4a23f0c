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
#include "support/k_star.hpp"

namespace {

using namespace adpilot;
using control::BinLearning;
using control::LearnPhase;

control::Config shipped_config() {
  return runtime::control_config(
      runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml"));
}

// The gate alone: no guarded trial (control.trial.duration_s: 0), the gain is installed at once.
control::Config without_trial(control::Config c) {
  c.control.trial.duration_s = 0.0;
  return c;
}

// A window result that passes the gate: K* of the bin (the report's K0 does not: ρ = 0.99994).
control::WindowResult passing_result(const control::Config& c, int bin, int attempt);

std::vector<double> k0_of(const control::Config& c) {
  return std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4);
}

// The bin's nominal ZOH model and its K* by Algorithm 1: the independent truth.
model::LateralModel nominal_model(const control::Config& c, int bin) {
  model::LateralParams car = c.vehicle;
  car.speed_mps = control::bin_design_speed(c.control, bin);
  return model::zoh_lateral_model(car);
}

Eigen::RowVector4d k_star_of(const control::Config& c, int bin) {
  return test::model_k_star(c.vehicle, control::bin_design_speed(c.control, bin), c.control.q_diag,
                            c.control.r, c.control.k0);
}

control::WindowResult passing_result(const control::Config& c, int bin, int attempt) {
  control::WindowResult r;
  r.bin = bin;
  r.attempt = attempt;
  r.ok = true;
  r.k = k_star_of(c, bin);
  r.reason = "accepted";
  return r;
}

// The trial's length in ticks: control.trial.duration_s at the sample time, rounded up.
int trial_ticks(const control::Config& c) {
  return static_cast<int>(std::ceil(c.control.trial.duration_s / c.control.sample_time_s));
}

}  // namespace

TEST_CASE("a bin learns K* from exact transitions of its nominal model and installs it") {
  const control::Config c = without_trial(shipped_config());
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  const int bin = 0;
  BinLearning unit(c, bin, false);
  REQUIRE(unit.collecting());
  REQUIRE(unit.status().phase == LearnPhase::kExploring);

  const model::LateralModel m = nominal_model(c, bin);
  const Eigen::RowVector4d k_star = k_star_of(c, bin);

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

TEST_CASE("learning from the window, a bin counts its transitions as the in-loop learner would") {
  control::Config states = shipped_config();
  REQUIRE(states.control.learn_from == runtime::ControlConfig::LearnFrom::kStates);
  control::Config window = states;
  window.control.learn_from = runtime::ControlConfig::LearnFrom::kWindow;
  BinLearning storing(states, 0, false);  // Algorithm 2's learner in the loop: the truth
  BinLearning counting(window, 0, false);
  const model::LateralModel m = nominal_model(states, 0);
  Eigen::Vector4d x(0.05, 0.0, 0.02, 0.0);
  const double nan = std::nan("");
  for (int k = 0; k < states.control.learning_samples + 5; ++k) {
    const double u = -(states.control.k0 * x)(0, 0);
    Eigen::Vector4d next = m.a * x + m.b * u;
    const bool rejected = k % 17 == 3;  // a non-finite entry now and then
    const double u_seen = rejected && k % 2 == 0 ? nan : u;
    if (rejected && k % 2 != 0) {
      next(1) = nan;
    }
    INFO("transition " << k);
    CHECK(counting.add_transition(x, u_seen, next) == storing.add_transition(x, u_seen, next));
    CHECK(counting.status().samples == storing.status().samples);
    CHECK(counting.status().rejected_samples == storing.status().rejected_samples);
    x = m.a * x + m.b * u;
  }
  CHECK(counting.status().rejected_samples > 0);
  // It has no learner of its own: the helper's window result decides (finish_window).
  control::GainSchedule gains(window.control.speed_bin_edges_mps, k0_of(window));
  const BinLearning::Outcome out = counting.learn(counting.initial_gain(), gains);
  CHECK_FALSE(out.accepted);
  CHECK(std::string(counting.status().message).find("learn_from: window") != std::string::npos);
  CHECK_FALSE(gains.is_learned(0));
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

TEST_CASE("a window result is taken only for the awaited attempt, and a silent helper times out") {
  const control::Config c = without_trial(shipped_config());
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  BinLearning unit(c, 0, false);
  BinLearning::Outcome out;
  control::WindowResult r;
  r.bin = 0;
  r.attempt = 1;
  r.ok = true;
  r.k = k_star_of(c, 0);  // passes the gate (the report's K0 does not: its ρ is 0.99994)
  r.reason = "accepted";
  CHECK_FALSE(unit.finish_window(r, gains, &out));  // nothing awaited yet
  unit.await_window(1'000'000);
  CHECK(unit.awaiting_window());
  CHECK_FALSE(unit.collecting());  // no exploration while the helper learns
  control::WindowResult stale = r;
  stale.attempt = 2;
  CHECK_FALSE(unit.finish_window(stale, gains, &out));
  control::WindowResult other_bin = r;
  other_bin.bin = 1;
  CHECK_FALSE(unit.finish_window(other_bin, gains, &out));
  CHECK_FALSE(unit.expire_window(1'000'000 + 10'000'000, 10'000'000, gains, &out));
  REQUIRE(unit.finish_window(r, gains, &out));
  CHECK(out.accepted);
  CHECK(gains.is_learned(0));
  CHECK(std::string(unit.status().message) == "accepted");

  // A refused result keeps the helper's reason; then a helper that never answers.
  BinLearning bin1(c, 1, false);
  bin1.await_window(0);
  control::WindowResult refused;
  refused.bin = 1;
  refused.attempt = 1;
  refused.ok = false;
  refused.reason = "not_identifiable: standard error 14 % of c";
  REQUIRE(bin1.finish_window(refused, gains, &out));
  CHECK_FALSE(out.accepted);
  CHECK(std::string(bin1.status().message) == refused.reason);
  CHECK(bin1.collecting());  // collects again
  bin1.await_window(5'000'000);
  CHECK_FALSE(bin1.expire_window(15'000'000, 10'000'000, gains, &out));
  REQUIRE(bin1.expire_window(15'000'001, 10'000'000, gains, &out));
  CHECK_FALSE(out.accepted);
  CHECK(bin1.status().attempts == 2);
  CHECK(std::string(bin1.status().message).find("window_timeout_s") != std::string::npos);
  CHECK_FALSE(gains.is_learned(1));
}

TEST_CASE("a gain through the gate drives a guarded trial and is installed only when it passes") {
  const control::Config c = shipped_config();
  REQUIRE(c.control.trial.duration_s == 1.5);  // config/sim.yaml
  const int n = trial_ticks(c);
  REQUIRE(n == 19);  // 1.5 s / 0.083 s = 18.07
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  BinLearning unit(c, 0, false);
  for (int i = 0; i < 100; ++i) {
    unit.add_reference_cost(0.04);  // the previous gain's cost per tick while collecting
  }
  unit.await_window(0);
  BinLearning::Outcome out;
  const control::WindowResult r = passing_result(c, 0, 1);
  REQUIRE(unit.finish_window(r, gains, &out));
  CHECK(out.trial);
  CHECK_FALSE(out.accepted);
  CHECK_FALSE(out.finished);
  REQUIRE(unit.on_trial());
  CHECK_FALSE(unit.collecting());
  CHECK_FALSE(gains.is_learned(0));  // not installed while on trial
  CHECK(unit.status().phase == LearnPhase::kValidating);
  CHECK(unit.trial_gain().isApprox(r.k));
  // Budget: cost_factor × 0.04 per tick × n ticks; ticks well inside it pass.
  CHECK(unit.trial().cost_budget() == Approx(c.control.trial.cost_factor * 0.04 * n));
  for (int i = 1; i < n; ++i) {
    INFO("tick " << i);
    REQUIRE_FALSE(unit.observe_trial(0.01, 0.01, 0.01, gains, &out));
  }
  REQUIRE(unit.observe_trial(0.01, 0.01, 0.01, gains, &out));
  CHECK(out.accepted);
  CHECK(out.finished);
  CHECK_FALSE(unit.on_trial());
  CHECK(unit.status().phase == LearnPhase::kApplied);
  REQUIRE(gains.is_learned(0));
  for (int i = 0; i < 4; ++i) {
    CHECK(gains.gain_for_bin(0)[static_cast<std::size_t>(i)] == r.k(0, i));
  }
  CHECK(std::string(unit.status().message).rfind("trial passed: 19 ticks", 0) == 0);
}

TEST_CASE("a trial breach refuses the attempt: the bin collects again and installs nothing") {
  const control::Config c = shipped_config();
  const int n = trial_ticks(c);
  control::GainSchedule gains(c.control.speed_bin_edges_mps, k0_of(c));
  BinLearning unit(c, 0, false);
  const double reference = 0.05;
  unit.add_reference_cost(reference);
  const double budget = c.control.trial.cost_factor * reference * n;
  struct Breach {
    const char* what;
    double x1, x3, cost;
    int tick;  // the watched tick it breaches on (1-based)
  };
  // Offset and heading beyond the bounds on the 3rd tick; a cost of budget/4 + a little per
  // tick exceeds the budget on the 4th (4 × (budget/4 + ε) > budget, 3 × … < budget).
  const Breach breaches[] = {
      {"lateral offset", 0.0, 0.0, 0.0, 3},
      {"heading", 0.0, 0.0, 0.0, 3},
      {"cost", 0.0, 0.0, budget / 4 * (1 + 1e-9), 4},
  };
  for (int attempt = 1; attempt <= BinLearning::kMaxAttempts; ++attempt) {
    const Breach& b = breaches[attempt - 1];
    INFO("attempt " << attempt << ": " << b.what);
    unit.await_window(0);
    BinLearning::Outcome out;
    REQUIRE(unit.finish_window(passing_result(c, 0, attempt), gains, &out));
    REQUIRE(unit.on_trial());
    bool ended = false;
    int tick = 0;
    while (!ended) {
      ++tick;
      REQUIRE(tick <= n);
      const bool now = tick == b.tick;
      const double x1 = attempt == 1 && now ? 1.001 * c.control.trial.max_offset_m : 0.0;
      const double x3 = attempt == 2 && now ? -1.001 * c.control.trial.max_heading_rad : 0.0;
      ended = unit.observe_trial(x1, x3, b.cost, gains, &out);
    }
    CHECK(tick == b.tick);
    CHECK_FALSE(out.accepted);
    CHECK_FALSE(unit.on_trial());
    CHECK(unit.status().trial_breached);
    CHECK(unit.status().attempts == attempt);
    CHECK(std::string(unit.status().message).find(b.what) != std::string::npos);
    CHECK_FALSE(gains.is_learned(0));
    CHECK(out.finished == (attempt == BinLearning::kMaxAttempts));
    CHECK(unit.collecting() == (attempt < BinLearning::kMaxAttempts));
  }
  CHECK(unit.status().phase == LearnPhase::kFailed);
}
