// The in-memory gain schedule: bins over the speed edges, the learned gain of a bin or K0, and
// refusal of unusable gains and tables.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "adpilot/control/gain_schedule.hpp"

using adpilot::control::GainSchedule;

namespace {

const std::vector<double> kEdges{0.0, 0.5, 1.0, 1.5};
const std::vector<double> kK0{1.0, 2.0, 3.0, 4.0};

}  // namespace

TEST_CASE("Schedule lookup: the bin's learned gain if present, else K0") {
  GainSchedule store(kEdges, kK0);
  CHECK(store.bin_count() == 3);
  CHECK(store.bin_of(-1.0) == 0);
  CHECK(store.bin_of(0.49) == 0);
  CHECK(store.bin_of(0.5) == 1);
  CHECK(store.bin_of(1.49) == 2);
  CHECK(store.bin_of(1.5) == 2);  // at or above the last edge: last bin
  CHECK(store.bin_of(10.0) == 2);
  CHECK(store.bin_of(std::nan("")) == 0);
  CHECK(store.gain_for_speed(0.7) == kK0);
  const double k[] = {9, 8, 7, 6};
  REQUIRE(store.set_learned(1, k, 4));
  CHECK(store.gain_for_speed(0.7) == std::vector<double>{9, 8, 7, 6});
  CHECK(store.gain_for_speed(0.2) == kK0);
  CHECK(store.gain_for_speed(1.2) == kK0);
  CHECK(store.is_learned(1));
  store.clear_learned(1);
  CHECK(store.gain_for_speed(0.7) == kK0);
}

TEST_CASE("Invalid learned gains are refused and change nothing") {
  GainSchedule store(kEdges, kK0);
  const double bad[] = {1, std::numeric_limits<double>::infinity(), 3, 4};
  const double good[] = {1, 2, 3, 5};
  CHECK_FALSE(store.set_learned(0, bad, 4));
  CHECK_FALSE(store.set_learned(0, good, 3));
  CHECK_FALSE(store.set_learned(3, good, 4));
  CHECK_FALSE(store.is_learned(0));
  CHECK_THROWS_AS(GainSchedule({0.0}, kK0), std::invalid_argument);
  CHECK_THROWS_AS(GainSchedule({0.0, 0.0}, kK0), std::invalid_argument);
  CHECK_THROWS_AS(GainSchedule(kEdges, {}), std::invalid_argument);
}
