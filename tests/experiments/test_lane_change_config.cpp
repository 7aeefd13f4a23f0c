// The shipped_text config/sim.yaml loads; errors name the file, line, key and allowed range.
#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>

#include "adpilot/experiments/lane_change_config.hpp"
#include "adpilot/runtime/config_error.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot;
using Catch::Matchers::Contains;

namespace {
std::string shipped_text() {
  std::ifstream in(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}
int text_line_of(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  int line = 1;
  for (std::size_t i = 0; i < at; ++i) {
    line += text[i] == '\n';
  }
  return line;
}
std::string error_of(const std::string& text) {
  test::TempDir dir;
  const auto path = dir.write("sim.yaml", text);
  try {
    experiments::load_lane_change_config(path);
  } catch (const runtime::ConfigError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("The shipped_text simulator configuration loads with the documented defaults") {
  const auto c =
      experiments::load_lane_change_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
  CHECK(c.car.sample_time_s == 0.083);
  CHECK(c.learning_steps == 100);
  CHECK(c.k0(2) == 2.0002);
  CHECK(c.discretisation == model::Discretisation::kZeroOrderHold);
  CHECK(c.lane_width_m == 0.3);
}

TEST_CASE("Configuration errors name file, line, key and range") {
  const std::string base = shipped_text();
  {
    const auto text = replace(base, "speed_mps: 0.3", "speed_mps: -1");
    const auto e = error_of(text);
    CHECK_THAT(e,
               Contains("sim.yaml:" + std::to_string(text_line_of(text, "speed_mps: -1")) + ":"));
    CHECK_THAT(e, Contains("vehicle.speed_mps") && Contains("[0.01, 100]"));
  }
  {
    const auto text = replace(base, "k0: [0.0047, -0.0447, 2.0002, 0.0002]", "k0: [1, 2]");
    CHECK_THAT(error_of(text), Contains("control.k0") && Contains("expected 4"));
  }
  {
    const auto text = replace(base, "count: 10", "count: ten");
    CHECK_THAT(error_of(text), Contains("exploration.count") && Contains("not an integer"));
  }
  {
    const auto text = replace(base, "omega_max_rad_s: 30.0", "omega_max_rad_s: 40.0");
    CHECK_THAT(error_of(text), Contains("exploration.omega_max_rad_s"));
  }
  {
    const auto text = replace(base, "  discretisation: zoh\n", "  discretisation: exact\n");
    CHECK_THAT(error_of(text), Contains("sim.discretisation") && Contains("zoh, euler"));
  }
  {
    const auto text = replace(base, "  mass_kg: 3.0\n", "  mass_kg: 3.0\n  colour: red\n");
    CHECK_THAT(error_of(text), Contains("vehicle.colour") && Contains("unknown key"));
  }
  {
    const auto text = replace(base, "  mass_kg: 3.0\n", "");
    CHECK_THAT(error_of(text), Contains("vehicle.mass_kg") && Contains("missing"));
  }
  CHECK_THAT(error_of("vehicle: [1, 2\n"), Contains("not valid YAML"));
  CHECK_THAT(error_of(base + "extra: {}\n"), Contains("unknown section"));
}

TEST_CASE("A missing configuration file is reported") {
  CHECK_THROWS_WITH(experiments::load_lane_change_config("/nonexistent/sim.yaml"),
                    Contains("/nonexistent/sim.yaml") && Contains("cannot open"));
}
