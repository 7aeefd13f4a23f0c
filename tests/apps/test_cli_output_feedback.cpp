// The adpilot CLI end to end for output feedback (Algorithm 4): `adpilot learn --output-feedback`
// on an input/output CSV written by `adpilot sim lane-change --output-feedback` recovers the
// model-based K*Θ of the simulated car, a CSV of the one-output benchmark plant gives the SciPy
// values of docs/notes-adp.md §2.2, and bad input gives a short error with exit code 1 or 2.
#include <sys/wait.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/experiments/lane_change_config.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/math/state_reconstruction.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/run_command.hpp"
#include "support/temp_dir.hpp"

using Catch::Matchers::Contains;

namespace {

using Output = adpilot::test::CommandOutput;

Output run(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOT_CLI) + " " + args + " 2>&1");
}

// The numbers of the JSON matrix stored under `key` ("key":[[…],[…]]).
std::vector<double> json_matrix(const std::string& text, const std::string& key) {
  const auto at = text.find("\"" + key + "\":[[");
  REQUIRE(at != std::string::npos);
  const auto begin = at + key.size() + 3;
  const auto end = text.find("]]", begin);
  const std::string body = text.substr(begin, end - begin);
  std::vector<double> out;
  const std::regex number(R"([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)");
  for (std::sregex_iterator it(body.begin(), body.end(), number), e; it != e; ++it) {
    out.push_back(std::stod(it->str()));
  }
  return out;
}

std::string list(const Eigen::MatrixXd& m) {
  std::ostringstream s;
  s << std::setprecision(17);
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    s << (i ? "," : "") << m(i);
  }
  return s.str();
}

const std::string kConfig = std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml";

struct CarTruth {
  Eigen::MatrixXd theta, k0_tilde, k_tilde, p_tilde;
};

// Model-based answer for the shipped car: Algorithm 3 with Q = I2 on y = (x1, x3), R = 1,
// mapped to z by Θ of eq. (25); K̃0 = K0Θ from the config's full-state K0.
CarTruth car_truth() {
  const auto c = adpilot::experiments::load_lane_change_config(kConfig);
  const auto plant = adpilot::model::zoh_lateral_model(c.car);
  Eigen::MatrixXd cm = Eigen::MatrixXd::Zero(2, 4);
  cm(0, 0) = 1.0;
  cm(1, 2) = 1.0;
  CarTruth t;
  t.theta = adpilot::math::state_reconstruction(plant.a, plant.b, cm, 2).theta;
  const auto pi =
      adpilot::math::policy_iteration_output(plant.a, plant.b, cm, Eigen::Matrix2d::Identity(),
                                             Eigen::MatrixXd::Identity(1, 1), c.k0, {1e-12, 100});
  t.k0_tilde = c.k0 * t.theta;
  t.k_tilde = pi.k * t.theta;
  t.p_tilde = t.theta.transpose() * pi.p * t.theta;
  return t;
}

double rel(const std::vector<double>& v, const Eigen::MatrixXd& truth) {
  REQUIRE(static_cast<Eigen::Index>(v.size()) == truth.size());
  // JSON matrices are row by row; Eigen storage is column-major.
  const Eigen::MatrixXd t = truth.transpose();
  double num = 0.0;
  for (Eigen::Index i = 0; i < t.size(); ++i) {
    num += (v[i] - t(i)) * (v[i] - t(i));
  }
  return std::sqrt(num) / truth.norm();
}

std::string training_csv(const adpilot::test::TempDir& dir) {
  const std::string csv = dir.path() + "/io.csv";
  const auto sim =
      run("sim lane-change --config " + kConfig + " --output-feedback --training-csv " + csv);
  INFO(sim.out);
  REQUIRE(sim.status == 0);
  return csv;
}

}  // namespace

TEST_CASE("adpilot learn --output-feedback --json on the simulator's CSV recovers K*Theta") {
  adpilot::test::TempDir dir;
  const std::string csv = training_csv(dir);
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  CHECK(header == "k,u1,y1,y2");
  const CarTruth t = car_truth();
  const auto learn =
      run("learn " + csv + " --output-feedback --n-obs 2 --k0 " + list(t.k0_tilde) + " --json");
  INFO(learn.out);
  REQUIRE(learn.status == 0);
  CHECK_THAT(learn.out, Contains("\"converged\":true") && Contains("\"rank\":28") &&
                            Contains("\"rank_required\":28") && Contains("\"iterations\":") &&
                            Contains("\"samples\":98"));
  CHECK(rel(json_matrix(learn.out, "K"), t.k_tilde) < 1e-6);
  CHECK(rel(json_matrix(learn.out, "P"), t.p_tilde) < 1e-6);
}

TEST_CASE("adpilot learn --output-feedback honours the episode column") {
  adpilot::test::TempDir dir;
  std::ifstream in(training_csv(dir));
  std::ostringstream with_episodes;
  std::string line;
  std::getline(in, line);
  with_episodes << line << ",episode\n";
  for (int row = 0; std::getline(in, line); ++row) {
    with_episodes << line << "," << (row < 50 ? 0 : 1) << "\n";
  }
  const auto csv = dir.write("episodes.csv", with_episodes.str());
  const CarTruth t = car_truth();
  const auto learn =
      run("learn " + csv + " --output-feedback --n-obs 2 --k0 " + list(t.k0_tilde) + " --json");
  INFO(learn.out);
  REQUIRE(learn.status == 0);
  // Each episode's first N = 2 rows only fill z: 100 rows give 96 transitions.
  CHECK_THAT(learn.out, Contains("\"samples\":96") && Contains("\"episodes\":2"));
  CHECK(rel(json_matrix(learn.out, "K"), t.k_tilde) < 1e-6);
}

TEST_CASE(
    "adpilot learn --output-feedback gives the one-output benchmark K*Theta of docs/notes-adp.md") {
  // docs/notes-adp.md §2.2: A = [1.8 −0.77; 1 0], B = [1; 0], C = [1 −0.5], Q = R = 1, N = 2,
  // K*Θ = [0.83424 −0.62576 1.61012 −0.96367] (SciPy 1.17.1). Data: u = −K0x + η with
  // K0 = [1, −0.5], i.e. K̃0 = K0Θ on z.
  Eigen::Matrix2d a;
  a << 1.8, -0.77, 1.0, 0.0;
  const Eigen::Vector2d b(1.0, 0.0);
  const Eigen::RowVector2d c(1.0, -0.5);
  const Eigen::RowVector2d k0(1.0, -0.5);
  const Eigen::MatrixXd theta = adpilot::math::state_reconstruction(a, b, c, 2).theta;
  adpilot::adp::ExplorationConfig ec;
  ec.amplitude = 0.2;
  const adpilot::adp::SumOfSinusoids eta(ec, 0.083);
  std::ostringstream csv;
  csv << std::setprecision(17) << "k,u1,y1\n";
  Eigen::Vector2d x(1.0, -1.0);
  for (int k = 0; k < 40; ++k) {
    const double u = -(k0 * x)(0) + eta.value(0, k);
    csv << k << "," << u << "," << (c * x)(0) << "\n";
    x = a * x + b * u;
  }
  adpilot::test::TempDir dir;
  const auto path = dir.write("bench.csv", csv.str());
  const auto learn = run("learn " + path + " --output-feedback --n-obs 2 --k0 " + list(k0 * theta) +
                         " --eps 1e-10 --json");
  INFO(learn.out);
  REQUIRE(learn.status == 0);
  CHECK_THAT(learn.out, Contains("\"rank\":15") && Contains("\"rank_required\":15"));
  const auto k = json_matrix(learn.out, "K");
  REQUIRE(k.size() == 4);
  const double scipy[] = {0.83424, -0.62576, 1.61012, -0.96367};
  for (int i = 0; i < 4; ++i) {
    CHECK(k[i] == Approx(scipy[i]).margin(5e-6));
  }
}

TEST_CASE("adpilot sim lane-change --output-feedback --json reports K beside K*Theta and both J") {
  const auto r = run("sim lane-change --config " + kConfig + " --output-feedback --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("\"K0\":") && Contains("\"K_star_Theta\":") && Contains("\"J_K0\":") &&
                        Contains("\"J_K\":") && Contains("\"K0_source\":\"K0_state * Theta\""));
  const CarTruth t = car_truth();
  CHECK(rel(json_matrix(r.out, "K"), t.k_tilde) < 1e-6);
  CHECK(rel(json_matrix(r.out, "K0"), t.k0_tilde) < 1e-12);
  auto number = [&](const std::string& key) {
    const auto at = r.out.find("\"" + key + "\":");
    REQUIRE(at != std::string::npos);
    return std::stod(r.out.substr(at + key.size() + 3));
  };
  CHECK(number("J_K") < number("J_K0"));  // the learned gain changes lanes at lower cost
  CHECK(number("J_K") == Approx(number("J_K_star_Theta")).epsilon(1e-6));
}

TEST_CASE("adpilot bench --output-feedback times the learner on the simulator's CSV") {
  adpilot::test::TempDir dir;
  const std::string csv = training_csv(dir);
  const auto r = run("bench " + csv + " --output-feedback --k0 " + list(car_truth().k0_tilde) +
                     " --repeat 3 --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("\"samples\":98") && Contains("\"ok\":true") &&
                        Contains("\"us_per_learning\":"));
}

TEST_CASE("Bad output-feedback input gives a one-line error and exit code 1 or 2") {
  adpilot::test::TempDir dir;
  std::ostringstream still;  // no exploration: u and y constant, rank (30) fails
  still << "k,u1,y1,y2\n";
  for (int k = 0; k < 60; ++k) {
    still << k << ",0,0.3,0\n";
  }
  const auto flat = dir.write("flat.csv", still.str());
  const auto good = dir.write("good.csv", "k,u1,y1,y2\n0,0.1,0.3,0\n1,0.2,0.29,0.01\n");
  const auto state = dir.write("state.csv", "k,x1,x2,u1\n0,1,0,0.1\n1,0.9,0.1,0.2\n");
  const auto extra = dir.write("extra.csv", "k,u1,y1,y2,z9\n0,0.1,0.3,0,1\n");
  const auto nan = dir.write("nan.csv", "k,u1,y1,y2\n0,0.1,0.3,0\n1,0.2,NaN,0\n");
  const std::string k0 = " --k0 0.08,0.05,-0.02,2.3,0.03,-0.35";
  const std::string of = " --output-feedback --n-obs 2";
  struct Case {
    std::string args;
    int status;
    std::string message;
  };
  const Case cases[] = {
      {"learn " + good + " --output-feedback" + k0, 2, "needs --n-obs"},
      {"learn " + good + " --n-obs 2" + k0, 2, "--n-obs needs --output-feedback"},
      {"learn " + good + " --output-feedback --n-obs 2.5" + k0, 2, "not an integer"},
      {"learn " + good + " --output-feedback --n-obs 0" + k0, 2, "--n-obs must be >= 1"},
      {"learn " + good + " --output-feedback --n-obs 3" + k0, 1, "is not supported"},
      {"learn " + good + of + " --k0 1,2", 2, "--k0 needs 6 values"},
      {"learn " + good + of + k0 + " --q 1", 2, "--q needs 2 values"},
      {"learn " + good + of + k0 + " --r -1", 2, "R must be"},
      {"learn " + good + of + k0 + " --q -1,1", 2, "Q (on y) must be"},
      {"learn " + state + of + k0, 1, "need columns u1..um and y1..yr"},
      {"learn " + extra + of + k0, 1, "unexpected column 'z9'"},
      {"learn " + nan + of + k0, 1, "nan.csv:3:3:"},
      {"learn " + flat + of + k0, 1, "rank condition (30)"},
      {"sim lane-change --config " + kConfig + " --k0 1,2,3,4,5,6", 2,
       "--k0 needs --output-feedback"},
      {"sim lane-change --config " + kConfig + " --output-feedback --n-obs 3", 2,
       "only N = 2 is supported"},
      {"sim lane-change --config " + kConfig + " --output-feedback --k0 1,2", 2,
       "--k0 needs 6 values"},
      // The report's K0-bar: unstable with our default car (plant and controller, rho 1.27).
      {"sim lane-change --config " + kConfig +
           " --output-feedback --k0=-0.057,0.187,-0.182,3.016,0.276,-10.646",
       1, "does not stabilise"},
  };
  for (const auto& c : cases) {
    const auto r = run(c.args);
    INFO(c.args << "\n" << r.out);
    CHECK(r.status == c.status);
    CHECK_THAT(r.out, Contains(c.message));
    // One error line (a learning failure follows the few summary lines), never a stack dump.
    CHECK(std::count(r.out.begin(), r.out.end(), '\n') <= 6);
    std::size_t errors = 0;
    for (auto at = r.out.find("error:"); at != std::string::npos;
         at = r.out.find("error:", at + 1)) {
      ++errors;
    }
    CHECK(errors == 1);
  }
}
