// The simulator's effects in the configuration (sim: keys, a scenario's sim: block): off unless
// written, `realistic: true` fills what is not written, a scenario's block does not outlive
// the scenario, every range is enforced with file, line, key and allowed range, and describe()
// lists the effects that are on.
#include <catch2/catch.hpp>
#include <string>

#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "support/config_edit.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot;
using Catch::Matchers::Contains;
namespace rs = adpilot::runtime::realistic;

namespace {

std::string sim_yaml() {
  return test::read_file(test::config_dir() + "/sim.yaml");
}
// sim.yaml with `lines` (indented two spaces each) added to its sim: section, its scenario by
// absolute path (the copy is written elsewhere).
std::string sim_with(const std::string& lines) {
  const std::string text = test::replace_once(sim_yaml(), "scenario: scenarios/",
                                              "scenario: " + test::config_dir() + "/scenarios/");
  return test::replace_once(text, "  position_latency_s: 0.0 ",
                            lines + "  position_latency_s: 0.0 ");
}
// sim.yaml without the three noise keys it writes (so that `realistic` may fill them).
std::string sim_without_noise_keys(std::string text) {
  for (const char* key : {"  position_noise_m:", "  gyro_noise_radps:", "  position_latency_s:"}) {
    const auto at = text.find(key);
    REQUIRE(at != std::string::npos);
    text.erase(at, text.find('\n', at) + 1 - at);
  }
  return text;
}

}  // namespace

TEST_CASE("The shipped simulator configuration has every effect off") {
  const auto c = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  REQUIRE(c.sim.has_value());
  const runtime::SimEffects& e = c.sim->effects;
  CHECK_FALSE(e.any());
  CHECK_FALSE(e.realistic);
  CHECK(e.tyre == runtime::SimEffects::Tyre::kLinear);
  CHECK(e.servo_time_constant_s == 0.0);
  CHECK(c.sim->position_noise_m == 0.0);
  CHECK_THAT(runtime::describe(c), !Contains("effects"));
}

TEST_CASE("Each effect key is read and describe lists the effects that are on") {
  test::TempDir dir;
  const std::string text = sim_with(
      "  servo_time_constant_s: 0.07\n  tyre_model: fiala\n  tyre_friction_mu: 0.6\n"
      "  gyro_bias_radps: -0.01\n  gyro_bias_walk_radps_per_sqrt_s: 0.002\n"
      "  position_noise_correlation_s: 0.3\n  position_dropout_probability: 0.1\n"
      "  position_dropout_burst_s: 0.25\n  lateral_gust_n: 0.2\n"
      "  lateral_gust_time_constant_s: 0.8\n  floor_roughness_radps: 0.03\n");
  const auto c = runtime::load_daemon_config(dir.write("sim.yaml", text));
  const runtime::SimEffects& e = c.sim->effects;
  CHECK(e.servo_time_constant_s == 0.07);
  CHECK(e.tyre == runtime::SimEffects::Tyre::kFiala);
  CHECK(e.tyre_friction_mu == 0.6);
  CHECK(e.gyro_bias_radps == -0.01);
  CHECK(e.gyro_bias_walk_radps_per_sqrt_s == 0.002);
  CHECK(e.position_noise_correlation_s == 0.3);
  CHECK(e.position_dropout_probability == 0.1);
  CHECK(e.position_dropout_burst_s == 0.25);
  CHECK(e.lateral_gust_n == 0.2);
  CHECK(e.lateral_gust_time_constant_s == 0.8);
  CHECK(e.floor_roughness_radps == 0.03);
  CHECK_FALSE(e.realistic);
  const std::string d = runtime::describe(c);
  CHECK_THAT(d, Contains("effects: the plant is not the fitted model"));
  CHECK_THAT(d, Contains("servo lag: road wheel tau = 0.07 s"));
  CHECK_THAT(d, Contains("Fiala brush model, mu = 0.6"));
  CHECK_THAT(d, Contains("gyro bias -0.01 rad/s, random walk 0.002"));
  CHECK_THAT(d, Contains("Gauss-Markov, tau = 0.3 s"));
  CHECK_THAT(d, Contains("fix dropouts p = 0.1 in bursts of 0.25 s"));
  CHECK_THAT(d, Contains("lateral gusts sigma = 0.2 N, tau = 0.8 s"));
  CHECK_THAT(d, Contains("floor roughness: white yaw disturbance, 0.03 rad/s"));
}

TEST_CASE("realistic: true fills every effect that is not written") {
  test::TempDir dir;
  const std::string text =
      sim_without_noise_keys(sim_with("  realistic: true\n  servo_time_constant_s: 0.1\n"));
  const auto c = runtime::load_daemon_config(dir.write("sim.yaml", text));
  const runtime::SimConfig& s = *c.sim;
  CHECK(s.effects.realistic);
  CHECK(s.effects.servo_time_constant_s == 0.1);  // written: kept
  CHECK(s.effects.tyre == rs::kTyre);
  CHECK(s.effects.tyre_friction_mu == rs::kTyreFrictionMu);
  CHECK(s.effects.gyro_bias_radps == rs::kGyroBiasRadps);
  CHECK(s.effects.gyro_bias_walk_radps_per_sqrt_s == rs::kGyroBiasWalkRadpsPerSqrtS);
  CHECK(s.effects.position_noise_correlation_s == rs::kPositionNoiseCorrelationS);
  CHECK(s.effects.position_dropout_probability == rs::kPositionDropoutProbability);
  CHECK(s.effects.position_dropout_burst_s == rs::kPositionDropoutBurstS);
  CHECK(s.effects.lateral_gust_n == rs::kLateralGustN);
  CHECK(s.effects.lateral_gust_time_constant_s == rs::kLateralGustTimeConstantS);
  CHECK(s.effects.floor_roughness_radps == rs::kFloorRoughnessRadps);
  CHECK(s.position_noise_m == rs::kPositionNoiseM);
  CHECK(s.gyro_noise_radps == rs::kGyroNoiseRadps);
  CHECK(s.position_latency_s == rs::kPositionLatencyS);
  CHECK_THAT(runtime::describe(c), Contains("effects (realistic set)"));
  // The noise keys config/sim.yaml writes (0.0) win over the realistic set.
  const auto written =
      runtime::load_daemon_config(dir.write("written.yaml", sim_with("  realistic: true\n")));
  CHECK(written.sim->position_noise_m == 0.0);
  CHECK(written.sim->effects.servo_time_constant_s == rs::kServoTimeConstantS);
}

TEST_CASE("A scenario's sim block applies on top of the file and not to the next scenario") {
  const std::string realistic = test::config_dir() + "/scenarios/learn_realistic.yaml";
  auto c = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  runtime::load_scenario(realistic, c);
  CHECK(c.sim->effects.realistic);
  CHECK(c.sim->effects.tyre == runtime::SimEffects::Tyre::kFiala);
  CHECK(c.sim->position_noise_m == rs::kPositionNoiseM);  // the block is not the file: filled
  CHECK(c.sim->neighbours.size() == 2);
  runtime::load_scenario(test::config_dir() + "/scenarios/abort.yaml", c);
  CHECK_FALSE(c.sim->effects.any());
  CHECK(c.sim->position_noise_m == 0.0);
  // Through sim.scenario as well.
  test::TempDir dir;
  const auto d = runtime::load_daemon_config(dir.write(
      "sim.yaml", test::replace_once(sim_yaml(), "scenario: scenarios/learn_and_change.yaml",
                                     "scenario: " + realistic)));
  CHECK(d.sim->effects.servo_time_constant_s == rs::kServoTimeConstantS);
  CHECK(d.sim->file_effects.effects.servo_time_constant_s == 0.0);
}

TEST_CASE("Broken effect keys name file, line, key and allowed range") {
  struct Case {
    const char* line;     // added to the sim: section (or the scenario's sim: block)
    const char* key;      // the key path the error must name
    const char* allowed;  // and the range or choices it must state
  };
  const Case cases[] = {
      {"servo_time_constant_s: 1.5", "sim.servo_time_constant_s", "[0, 1]"},
      {"servo_time_constant_s: fast", "sim.servo_time_constant_s", "not a finite number"},
      {"tyre_model: slick", "sim.tyre_model", "linear, fiala"},
      {"tyre_friction_mu: 0", "sim.tyre_friction_mu", "(0, 2]"},
      {"tyre_friction_mu: 2.5", "sim.tyre_friction_mu", "(0, 2]"},
      {"gyro_bias_radps: -1.5", "sim.gyro_bias_radps", "[-1, 1]"},
      {"gyro_bias_walk_radps_per_sqrt_s: -0.1", "sim.gyro_bias_walk_radps_per_sqrt_s", "[0, 1]"},
      {"position_noise_correlation_s: 11", "sim.position_noise_correlation_s", "[0, 10]"},
      {"position_dropout_probability: 1", "sim.position_dropout_probability", "[0, 1)"},
      {"position_dropout_probability: -0.1", "sim.position_dropout_probability", "[0, 1)"},
      {"position_dropout_burst_s: -1", "sim.position_dropout_burst_s", "[0, 10]"},
      {"lateral_gust_n: 101", "sim.lateral_gust_n", "[0, 100]"},
      {"lateral_gust_time_constant_s: 0", "sim.lateral_gust_time_constant_s", "(0, 10]"},
      {"floor_roughness_radps: 11", "sim.floor_roughness_radps", "[0, 10]"},
      {"realistic: maybe", "sim.realistic", "true, false"},
  };
  test::TempDir dir;
  for (const Case& k : cases) {
    const std::string text = sim_with(std::string("  ") + k.line + "\n");
    const std::string e = test::config_error_of(dir.write("sim.yaml", text));
    INFO(k.line << " -> " << e);
    CHECK_THAT(e, Contains("sim.yaml:" + std::to_string(test::line_of(text, k.line)) + ": "));
    CHECK_THAT(e, Contains(k.key));
    CHECK_THAT(e, Contains(k.allowed));
  }
  // A scenario's block: the scenario file's name and line; its keys only.
  const std::string sim = test::replace_once(
      sim_yaml(), "scenario: scenarios/learn_and_change.yaml", "scenario: broken.yaml");
  dir.write("sim.yaml", sim);
  for (const Case& k : {Case{"  servo_time_constant_s: 2", "sim.servo_time_constant_s", "[0, 1]"},
                        Case{"  seed: 3", "sim.seed", "unknown key (known: position_noise_m"}}) {
    const std::string scenario = std::string("sim:\n") + k.line + "\nrequests: []\n";
    dir.write("broken.yaml", scenario);
    const std::string e = test::config_error_of(dir.path() + "/sim.yaml");
    INFO(k.line << " -> " << e);
    CHECK_THAT(e,
               Contains("broken.yaml:" + std::to_string(test::line_of(scenario, k.line)) + ": "));
    CHECK_THAT(e, Contains(k.key));
    CHECK_THAT(e, Contains(k.allowed));
  }
}
