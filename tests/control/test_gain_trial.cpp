// The guarded trial's monitor (control/gain_trial.hpp) and the fixed-capacity text it reports in
// (control/text_buffer.hpp). Truth: the bounds and budget written out here, and printf's %.3g.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include "adpilot/control/gain_trial.hpp"
#include "adpilot/control/text_buffer.hpp"

using adpilot::control::GainTrial;
using adpilot::control::TextBuffer;
using adpilot::control::TrialConfig;
using adpilot::control::TrialVerdict;

TEST_CASE("TextBuffer writes numbers as printf's %.3g does") {
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> mantissa(1.0, 10.0), exponent(-12.0, 12.0);
  std::vector<double> values = {0.0,      -0.0,     1.0,    9.995,   9.9949, 99.95,
                                999.5,    1e-4,     1e-5,   0.125,   2.5,    1000,
                                999.4999, 123456.0, 5e-324, 1.7e308, 0.1,    0.00099995};
  for (int i = 0; i < 20000; ++i) {
    values.push_back(mantissa(rng) * std::pow(10.0, std::floor(exponent(rng))));
  }
  for (double v : values) {
    for (double s : {v, -v}) {
      TextBuffer<64> b;
      b.number(s);
      char expected[64];
      std::snprintf(expected, sizeof expected, "%.3g", s);
      INFO(s);
      REQUIRE(std::string(b.c_str()) == expected);
    }
  }
  TextBuffer<64> special;
  special.number(std::numeric_limits<double>::infinity()).text(" ").number(std::nan(""));
  CHECK(std::string(special.c_str()) == "inf nan");
}

TEST_CASE("TextBuffer writes integers and cuts what does not fit") {
  TextBuffer<64> b;
  b.integer(0).text(" ").integer(-42).text(" ").integer(std::numeric_limits<long>::min());
  CHECK(std::string(b.c_str()) == "0 -42 " + std::to_string(std::numeric_limits<long>::min()));
  TextBuffer<8> small;
  small.text("0123456789");
  CHECK(std::string(small.c_str()) == "0123456");  // 7 characters and the NUL
}

TEST_CASE("a trial passes after its ticks within bounds and budget") {
  TrialConfig c;  // 0.1 m, 0.2 rad, factor 3
  GainTrial t;
  t.start(c, 5, 2.0);  // budget 3 × 2 × 5 = 30
  CHECK(t.cost_budget() == 30.0);
  REQUIRE(t.observe(0.0, 0.0, 6.0) == TrialVerdict::kRunning);  // starts inside half of it
  for (int i = 2; i < 5; ++i) {
    REQUIRE(t.observe(0.099, -0.199, 6.0) == TrialVerdict::kRunning);  // 6 per tick: 30 at the end
  }
  CHECK(t.observe(-0.099, 0.199, 6.0) == TrialVerdict::kPassed);  // exactly the budget
  CHECK_FALSE(t.active());
  CHECK(t.ticks_done() == 5);
  CHECK(std::string(t.reason()) == "5 ticks, measured cost 30 within 30");
}

TEST_CASE("a trial breaches on the first tick out of bounds, over budget or not finite") {
  const TrialConfig c;
  struct Case {
    double x1, x3, cost;
    TrialVerdict verdict;
    const char* reason;
  };
  const Case cases[] = {
      {0.1001, 0.0, 0.0, TrialVerdict::kOffset, "|x1| 0.1 m > 0.1 m after 2 of 5 ticks"},
      {0.0, -0.25, 0.0, TrialVerdict::kHeading, "|x3| 0.25 rad > 0.2 rad after 2 of 5 ticks"},
      {0.0, 0.0, 25.0, TrialVerdict::kCost,
       "measured cost 31 > 30 (3 x the previous gain's) after 2 of 5 ticks"},
      {std::nan(""), 0.0, 0.0, TrialVerdict::kOffset, "|x1| nan m > 0.1 m after 2 of 5 ticks"},
      {0.0, 0.0, std::nan(""), TrialVerdict::kCost,
       "measured cost nan > 30 (3 x the previous gain's) after 2 of 5 ticks"},
  };
  for (const Case& cs : cases) {
    INFO(cs.reason);
    GainTrial t;
    t.start(c, 5, 2.0);
    REQUIRE(t.observe(0.0, 0.0, 6.0) == TrialVerdict::kRunning);
    CHECK(t.observe(cs.x1, cs.x3, cs.cost) == cs.verdict);
    CHECK_FALSE(t.active());
    CHECK(std::string(t.reason()) == cs.reason);
    CHECK(t.observe(0.0, 0.0, 0.0) == TrialVerdict::kRunning);  // over: nothing more happens
    CHECK(t.ticks_done() == 2);
  }
  // Not finite on the very first tick: a breach, never a wait.
  GainTrial t;
  t.start(c, 5, 2.0);
  CHECK(t.observe(std::nan(""), 0.0, 0.0) == TrialVerdict::kOffset);
  t.start(c, 5, 2.0);
  CHECK(t.observe(0.0, std::nan(""), 0.0) == TrialVerdict::kHeading);
}

TEST_CASE("a trial starts only once the car is inside half the envelope") {
  TrialConfig c;
  c.max_offset_m = 0.1;
  c.max_heading_rad = 0.2;
  c.cost_factor = 1e9;  // the envelope alone decides here
  GainTrial t;
  t.start(c, 3, 1.0, 3);  // waits at most 3 ticks
  // The previous gain left the car at 0.136 m: not started, nothing counted, not a breach.
  CHECK(t.observe(0.136, 0.0, 5.0) == TrialVerdict::kWaiting);
  CHECK(t.waiting());
  CHECK(std::string(t.reason()) ==
        "waiting for |x1| <= 0.05 m and |x3| <= 0.1 rad (|x1| 0.136 m, |x3| 0 rad)");
  CHECK(t.observe(0.04, 0.11, 5.0) == TrialVerdict::kWaiting);  // the heading too
  CHECK(t.ticks_done() == 0);
  CHECK(t.ticks_waited() == 2);
  CHECK(t.cost() == 0.0);
  // Inside half the envelope on both: it starts, and from then on the whole envelope applies.
  CHECK(t.observe(0.05, -0.1, 1.0) == TrialVerdict::kRunning);
  CHECK_FALSE(t.waiting());
  CHECK(t.observe(0.09, 0.19, 1.0) == TrialVerdict::kRunning);
  CHECK(t.observe(0.101, 0.0, 1.0) == TrialVerdict::kOffset);
  CHECK(std::string(t.reason()) == "|x1| 0.101 m > 0.1 m after 3 of 3 ticks");
  CHECK(t.cost() == 3.0);
  // A car that does not come back within the wait (3 ticks) gets its trial where it is, each
  // bound half of itself beyond the start: 0.136 + 0.05 m, 0.2 rad (0 + 0.1 < 0.2).
  t.start(c, 3, 1.0, 3);
  for (int i = 0; i < 3; ++i) {
    REQUIRE(t.observe(0.136, 0.0, 1.0) == TrialVerdict::kWaiting);
  }
  CHECK(t.observe(0.136, 0.0, 1.0) == TrialVerdict::kRunning);
  CHECK(t.observe(0.18, 0.2, 1.0) == TrialVerdict::kRunning);
  CHECK(t.observe(0.1861, 0.0, 1.0) == TrialVerdict::kOffset);
  CHECK(std::string(t.reason()) == "|x1| 0.186 m > 0.186 m after 3 of 3 ticks");
  // No wait: it starts at once against the envelope as configured.
  t.start(c, 3, 1.0, 0);
  CHECK(t.observe(0.136, 0.0, 1.0) == TrialVerdict::kOffset);
  CHECK(std::string(t.reason()) == "|x1| 0.136 m > 0.1 m after 1 of 3 ticks");
}
