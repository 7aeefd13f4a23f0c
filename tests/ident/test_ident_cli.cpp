// `adpilot learn --raw FILE.csv --config CONFIG --json` end to end: a window simulated from the
// true model (window_sim.hpp) written as CSV, learned by the real binary, compared with K* of the
// true model and with the library's own result on the same window.
#include <catch2/catch.hpp>
#include <regex>
#include <string>
#include <vector>

#include "adpilot/ident/window_learning.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/raw_window_file.hpp"
#include "adpilot/runtime/window_learning_config.hpp"
#include "ident/window_sim.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using Catch::Matchers::Contains;

namespace {

adpilot::test::CommandOutput run(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOT_CLI) + " " + args + " 2>&1");
}

// The numbers of the JSON value that follows "key": up to the matching close bracket/brace.
std::vector<double> json_numbers(const std::string& text, const std::string& key) {
  const auto at = text.find("\"" + key + "\":");
  REQUIRE(at != std::string::npos);
  std::size_t i = at + key.size() + 3;
  int depth = 0;
  std::size_t end = i;
  for (; end < text.size(); ++end) {
    const char c = text[end];
    if (c == '[' || c == '{') {
      ++depth;
    } else if (c == ']' || c == '}') {
      if (--depth <= 0) {
        ++end;
        break;
      }
    } else if (c == ',' && depth == 0) {
      break;
    }
  }
  const std::string body = text.substr(i, end - i);
  std::vector<double> out;
  const std::regex number(R"((?:^|[^a-z_])([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?))");
  for (std::sregex_iterator it(body.begin(), body.end(), number), e; it != e; ++it) {
    out.push_back(std::stod((*it)[1].str()));
  }
  return out;
}

const std::string kConfig = std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml";

}  // namespace

TEST_CASE("adpilot learn --raw --json learns K within 1 % of K* from a simulated window") {
  adpilot::test::WindowSim s;
  s.seed = 6;
  // config/sim.yaml is the simulator's default car, the same car as WindowSim's.
  const auto config = adpilot::runtime::load_daemon_config(kConfig);
  REQUIRE(config.vehicle.cornering_front_n_per_rad == s.car.cornering_front_n_per_rad);
  REQUIRE(config.control.sample_time_s == s.car.sample_time_s);
  const auto window = adpilot::test::simulate_window(s);
  adpilot::test::TempDir dir;
  const std::string csv = dir.path() + "/window.csv";
  adpilot::runtime::write_raw_window_file(window, csv);

  const auto r = run("learn --raw " + csv + " --config " + kConfig + " --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("\"status\":\"accepted\""));
  const auto k = json_numbers(r.out, "K");
  const auto k_model = json_numbers(r.out, "K_model");
  REQUIRE(k.size() == 4);
  REQUIRE(k_model.size() == 4);
  CHECK(json_numbers(r.out, "P").size() == 16);
  const Eigen::RowVector4d learned(k[0], k[1], k[2], k[3]);
  const Eigen::RowVector4d model_based(k_model[0], k_model[1], k_model[2], k_model[3]);
  const Eigen::RowVector4d k_star = adpilot::test::true_optimal_gain(s);
  CHECK((learned - k_star).norm() / k_star.norm() < 0.01);
  CHECK((learned - model_based).norm() / model_based.norm() < 1e-3);
  // The same computation in-process (the daemon's mapping of the configuration) gives the same K.
  const auto lib = adpilot::ident::learn_from_window(
      window, adpilot::runtime::window_learning_config(config, &window));
  REQUIRE(lib.ok());
  CHECK((learned - lib.k).norm() < 1e-12 * lib.k.norm());
  // parameters: {"c": {"value", "stderr", "initial"}}.
  const auto c = json_numbers(r.out, "parameters");
  REQUIRE(c.size() == 3);
  CHECK(c[0] == Approx(lib.ident.parameters[0].value).epsilon(1e-12));
  CHECK(std::abs(c[0] - 5.0) < 4.0 * c[1]);
  const auto rms = json_numbers(r.out, "residual_rms");
  REQUIRE(rms.size() == 2);
  CHECK(rms[0] < 2 * s.sigma_fix_m);
  CHECK(rms[1] < 2 * s.sigma_gyro_radps);
  const auto rho = json_numbers(r.out, "rho_closed_loop");
  REQUIRE(rho.size() == 1);
  CHECK(rho[0] <= 0.995);
  CHECK(json_numbers(r.out, "samples") == std::vector<double>{100});
  CHECK(json_numbers(r.out, "iterations").size() == 3);
  // --repeat N (tools/run-bench) times N runs of the same computation: the same K, a time.
  const auto again = run("learn --raw " + csv + " --config " + kConfig + " --json --repeat 3");
  REQUIRE(again.status == 0);
  CHECK(json_numbers(again.out, "K") == k);
  REQUIRE(json_numbers(again.out, "fit_time_s").size() == 1);
  CHECK(json_numbers(again.out, "fit_time_s")[0] > 0.0);
  const auto bad = run("learn --raw " + csv + " --config " + kConfig + " --repeat 0");
  CHECK(bad.status != 0);
  CHECK_THAT(bad.out, Contains("--repeat must be in [1, 100000]"));
}

TEST_CASE("adpilot learn --raw refuses pure noise and bad files with a one-line reason") {
  adpilot::test::TempDir dir;
  adpilot::test::WindowSim s;
  s.seed = 8;
  s.zero_input = true;
  const std::string csv = dir.path() + "/noise.csv";
  adpilot::runtime::write_raw_window_file(adpilot::test::simulate_window(s), csv);
  const auto noise = run("learn --raw " + csv + " --config " + kConfig + " --json");
  INFO(noise.out);
  CHECK(noise.status == 1);
  CHECK_THAT(noise.out, Contains("\"status\":\"not_identifiable\"") &&
                            Contains("adpilot learn: refused: not_identifiable") &&
                            Contains("\"K\":null"));

  const std::string bad = dir.write("bad.csv", "t,u,y,r,v\n0,0.1,x,,\n");
  const auto b = run("learn --raw " + bad + " --config " + kConfig);
  CHECK(b.status == 1);
  CHECK_THAT(b.out, Contains(bad + ":2:7: y: 'x' is not a finite number"));

  const auto no_config = run("learn --raw " + bad);
  CHECK(no_config.status == 2);
  CHECK_THAT(no_config.out, Contains("--config"));
  const auto bad_fit = run("learn --raw " + csv + " --config " + kConfig + " --fit c,cf");
  CHECK(bad_fit.status == 2);
  CHECK_THAT(bad_fit.out, Contains("--fit: 'c' (front = rear) cannot be combined"));
}

TEST_CASE("adpilot learn --help documents --raw and the old path is unchanged") {
  const auto h = run("learn --help");
  CHECK(h.status == 0);
  CHECK_THAT(h.out, Contains("--raw FILE.csv --config CONFIG") && Contains("t,u,y,r,v") &&
                        Contains("rho_closed_loop") && Contains("--k0"));
  const auto old = run("learn");
  CHECK(old.status == 2);
  CHECK_THAT(old.out, Contains("expected exactly one CSV file"));
}
