// The adpilot CLI end to end: learning from a CSV recorded from the simulated plant recovers
// that plant's K*, and bad input gives a one-line error and a non-zero exit, never a crash.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <regex>
#include <sstream>
#include <string>

#include "adpilot/experiments/lane_change_config.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using Catch::Matchers::Contains;

namespace {

using Output = adpilot::test::CommandOutput;

Output run(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOT_CLI) + " " + args + " 2>&1");
}

std::vector<double> json_numbers_after(const std::string& text, const std::string& key) {
  const auto at = text.find("\"" + key + "\":");
  REQUIRE(at != std::string::npos);
  const auto end = text.find("]]", at);
  std::vector<double> out;
  const std::regex number(R"([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)");
  const std::string body = text.substr(at + key.size() + 3, end - at - key.size() - 3);
  for (std::sregex_iterator it(body.begin(), body.end(), number), e; it != e; ++it) {
    out.push_back(std::stod(it->str()));
  }
  return out;
}

const std::string kConfig = std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml";
const std::string kK0 = "--k0 0.0047,-0.0447,2.0002,0.0002";

}  // namespace

TEST_CASE("adpilot learn --json on a CSV recorded from the simulated plant recovers its K*") {
  adpilot::test::TempDir dir;
  const std::string csv = dir.path() + "/train.csv";
  const auto sim = run("sim lane-change --config " + kConfig + " --training-csv " + csv);
  REQUIRE(sim.status == 0);
  const auto learn = run("learn " + csv + " " + kK0 + " --json");
  INFO(learn.out);
  REQUIRE(learn.status == 0);
  CHECK_THAT(learn.out, Contains("\"converged\":true") && Contains("\"rank\":15") &&
                            Contains("\"rank_required\":15") && Contains("\"condition\":"));
  const auto k = json_numbers_after(learn.out, "K");
  REQUIRE(k.size() == 4);
  // K* from the model (Algorithm 1 on the ZOH model of the shipped car).
  const auto c = adpilot::experiments::load_lane_change_config(kConfig);
  const auto plant = adpilot::model::zoh_lateral_model(c.car);
  const auto truth =
      adpilot::math::policy_iteration(plant.a, plant.b, Eigen::Matrix4d::Identity(),
                                      Eigen::MatrixXd::Identity(1, 1), c.k0, {1e-12, 100});
  const Eigen::Vector4d learned(k[0], k[1], k[2], k[3]);
  CHECK((learned - truth.k.transpose()).norm() / truth.k.norm() < 1e-8);
  CHECK(json_numbers_after(learn.out, "P").size() == 16);
}

TEST_CASE("adpilot sim lane-change --json reports both gains, K* and the costs") {
  const auto r = run("sim lane-change --config " + kConfig + " --json");
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("\"K0\":") && Contains("\"K_star\":") && Contains("\"J_K0\":") &&
                        Contains("\"J_K\":") && Contains("\"relative_error\":") &&
                        Contains("\"iterations\":"));
}

TEST_CASE("adpilot study learning --json reports every seed, and the same counts in its summary") {
  const auto r = run("study learning --seeds 2 --config " + kConfig + " --json");
  INFO(r.out);
  REQUIRE(r.status == 0);  // none destabilising
  CHECK_THAT(r.out, Contains("\"seeds\":2") && Contains("\"accepted\":2") &&
                        Contains("\"destabilising\":0") && Contains("\"runs\":[{\"seed\":1,") &&
                        Contains("{\"seed\":2,") && Contains("\"median_relative_error\":"));
  const auto bad = run("study learning --seeds 2.5");
  CHECK(bad.status == 2);
  CHECK_THAT(bad.out, Contains("--seeds must be a whole number"));
  const auto unknown = run("study nothing");
  CHECK(unknown.status == 2);
  CHECK_THAT(unknown.out, Contains("expected the study's name: learning"));
}

TEST_CASE("Every command answers --help") {
  for (const char* c :
       {"--help", "learn --help", "sim --help", "sim lane-change --help", "bench --help"}) {
    const auto r = run(c);
    INFO(c);
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Contains("usage:"));
  }
}

// The subcommands `adpilot --help` lists (the lines after "commands:"), and the simulator's
// scenario: every one of them, found from the program's own listing rather than a list here.
std::vector<std::string> listed_commands() {
  const auto r = run("--help");
  REQUIRE(r.status == 0);
  const auto from = r.out.find("commands:\n");
  REQUIRE(from != std::string::npos);
  std::istringstream body(r.out.substr(from + 10));
  const std::regex entry(R"(  ([a-z][a-z-]*)  .*)");
  std::vector<std::string> names;
  std::smatch m;
  for (std::string l; std::getline(body, l);) {
    if (std::regex_match(l, m, entry)) {
      names.push_back(m[1].str());
    }
  }
  return names;
}

TEST_CASE("Every command answers --version with the project's version") {
  const std::string expected = "adpilot " ADPILOT_EXPECTED_VERSION "\n";
  std::vector<std::string> commands = listed_commands();
  CHECK(commands.size() >= 10);
  commands.emplace_back("sim lane-change");
  commands.emplace_back("");  // adpilot --version itself
  for (const std::string& c : commands) {
    const auto r = run(c + " --version");
    INFO("adpilot " << c << " --version: " << r.out);
    CHECK(r.status == 0);
    CHECK(r.out == expected);
  }
  // --help mentions it.
  CHECK_THAT(run("learn --help").out, Contains("--version"));
}

TEST_CASE("Bad input to adpilot learn gives a one-line error and a non-zero exit") {
  adpilot::test::TempDir dir;
  const auto good = dir.write("good.csv", "k,x1,x2,u1\n0,1,0,0.1\n1,0.9,0.1,0.2\n");
  const auto bad_number = dir.write("bad.csv", "k,x1,x2,u1\n0,1,0,0.1\n1,0.9,oops,0.2\n");
  const auto bad_count = dir.write("count.csv", "k,x1,x2,u1\n0,1,0,0.1\n1,0.9\n");
  const auto nan = dir.write("nan.csv", "k,x1,x2,u1\n0,1,0,0.1\n1,NaN,0,0.2\n");
  struct Case {
    std::string args;
    int status;
    std::string message;
  };
  const Case cases[] = {
      {"learn " + bad_number + " --k0 1,1", 1, "bad.csv:3:3:"},
      {"learn " + bad_count + " --k0 1,1", 1, "count.csv:3:3:"},
      {"learn " + nan + " --k0 1,1", 1, "nan.csv:3:2:"},
      {"learn " + dir.path() + "/missing.csv --k0 1,1", 1, "cannot open"},
      {"learn " + good + " --k0 1,1,1", 2, "--k0 needs 2 values"},
      {"learn " + good + " --k0 1,x", 2, "--k0 item 2: 'x' is not a finite number"},
      {"learn " + good + " --k0 1,1 --eps abc", 2, "--eps: 'abc' is not a finite number"},
      {"learn " + good + " --k0 1,1 --max-iterations 2.5", 2, "not an integer"},
      {"learn " + good + " --k0 1,1 --max-iterations 0", 2, "max_iterations"},
      {"learn " + good + " --k0 1,1 --q 1", 2, "--q needs 2 values"},
      {"learn " + good + " --k0 1,1 --r -1", 2, "R must be"},
      {"learn " + good + " --k0 1,1 --frobnicate", 2, "unknown option '--frobnicate'"},
      {"learn " + good, 2, "--k0 is required"},
      {"learn " + good + " --k0 1,1", 1, "rank condition (17)"},
      {"learn", 2, "expected exactly one CSV file"},
      {"sim lane-change --config " + dir.path() + "/none.yaml", 1, "cannot open"},
      {"frobnicate", 2, "unknown command"},
  };
  for (const auto& c : cases) {
    const auto r = run(c.args);
    INFO(c.args << "\n" << r.out);
    CHECK(r.status == c.status);
    CHECK_THAT(r.out, Contains(c.message));
    CHECK(std::count(r.out.begin(), r.out.end(), '\n') <= 4);  // short, not a stack dump
  }
}

TEST_CASE("adpilot pwm --mock reports the datasheet prescale, achieved frequency and counts") {
  const auto r = run("pwm --mock --freq 50 --set 0=1500 --set 1=1000 --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  // PCA9685 datasheet §7.3.5: prescale = round(osc / (4096 · f)) − 1 = round(122.07) − 1 = 121;
  // achieved f = osc / (4096 · (prescale + 1)) = 25e6 / (4096 · 122) = 50.0288 Hz.
  CHECK_THAT(r.out, Contains("\"prescale\":121"));
  const auto at = r.out.find("\"frequency_hz\":");
  REQUIRE(at != std::string::npos);
  CHECK(std::stod(r.out.substr(at + 15)) == Approx(25e6 / (4096.0 * 122)).epsilon(1e-9));
  // Counts: 1500 µs · 4096 / (1e6 / 50.0288) = 307.4 → 307; 1000 µs → 204.9 → 205.
  CHECK_THAT(r.out, Contains("\"channel\":0") && Contains("\"off\":307"));
  CHECK_THAT(r.out, Contains("\"channel\":1") && Contains("\"off\":205"));
}

TEST_CASE("adpilot pwm rejects malformed --set values") {
  const auto r = run("pwm --mock --set 0:1500");
  CHECK(r.status == 2);
  CHECK_THAT(r.out, Contains("--set"));
}
