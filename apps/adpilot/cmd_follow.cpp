// adpilot follow: the report's car-following experiments (§2.5, Figs. 22–29) in simulation —
// Algorithm 6 training on a circle, then the circle, mixed-road, platoon, oscillating-leader and
// friction-change tests. This file reads the command line; the scenarios are
// follow_scenarios.cpp.
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <string>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/experiments/follow_simulation.hpp"
#include "follow_scenarios.hpp"

namespace adpilot::cli {
namespace {

using follow_cli::Common;
using follow_cli::Settings;

// The command line: the scenario, the output, and the training and re-learning settings.
ArgParser follow_parser() {
  ArgParser p(
      "adpilot follow", "--scenario NAME [--json] [--csv FILE] [--seed N]",
      "The report's car-following experiments (part 3, Algorithm 6) in simulation. Each\n"
      "scenario first collects training data on a circle of r = 100 m at 20 m/s (0.5 s\n"
      "phase one, 10 s phase two, eq. (77) exploration) and learns the feedforward and\n"
      "the feedback policy; the follower is the CommonRoad single-track model, vehicle 1.\n"
      "Scenarios:\n"
      "  circle       r = 51.6 m, v_L = 20 m/s: J of the initial and the learned controller\n"
      "  mixed        the mixed road of Fig. 25 (radii 101.6 m and 51.6 m, 300 m straights)\n"
      "  platoon      seven followers, l2 string stability (79)-(80) for Q = 0.1, 1, 10, 100 I6\n"
      "  oscillating  v_L = 10 + 10 sin 2t on r = 101.6 m, Q = 0.5 I6 vs 10 I6\n"
      "  friction     mu x 0.9 -> 0.7 -> 0.5 (t = 0, 30, 60 s), re-learning 10.5 s after each\n"
      "               change (phase two driven by the feedback linearisation, see\n"
      "               --relearn-collection; projected solve of (74), --value-svd-threshold)");
  p.add_option("--scenario", "NAME",
               "circle | mixed | platoon | oscillating | friction (required)");
  p.add_flag("--json", "print one JSON object instead of the summary");
  p.add_option("--csv", "FILE", "write the run's time series (platoon: the norm table)");
  p.add_option("--seed", "N", "exploration seed (default 2024)");
  p.add_flag("--input-limits", "apply CommonRoad's acceleration and steering-angle limits");
  p.add_flag("--load-transfer", "simulate the package's load transfer (u1 h terms)");
  p.add_flag("--drop-policy-constant",
             "learn alpha without the constant basis function of Phi_alpha");
  p.add_option("--start-speed", "V", "follower speed at the start of training, m/s (default 10)");
  p.add_option("--step", "S", "simulation step of the test runs, s (default 0.0005)");
  p.add_option("--value-svd-threshold", "T",
               "friction re-learning: Phi_V block SVD threshold (1e-10; 0: full rank, (73))");
  p.add_option("--policy-svd-threshold", "T",
               "friction re-learning: policy block SVD threshold (1e-6; 0: full rank)");
  p.add_option("--relearn-collection", "NAME",
               "friction re-learning: what drives phase two: fl (default; the feedback\n"
               "linearisation), line12 (new u_d + alpha_1), running (the running controller)");
  p.add_option("--relearn-amplitude-scale", "A",
               "friction re-learning: phase-two psi = A x the training's m_j (default 0.5)");
  p.add_option("--relearn-max-frequency", "W",
               "friction re-learning: w_max of (77), rad/s (default 250)");
  p.add_option("--relearn-phase-two", "S", "friction re-learning: phase-two length, s (10)");
  p.add_option("--relearn-max-iterations", "N", "friction re-learning: iteration limit (100)");
  p.add_option("--relearn-fl-gain", "K",
               "friction re-learning: k of the collection's feedback linearisation (2 1/s)");
  p.add_flag("--relearn-warm",
             "friction re-learning: alpha_1 = the running policy (default: the collection's FL)");
  return p;
}

// The friction re-learning options (SVD thresholds and --relearn-*), checked in order.
void read_relearning(const ArgParser& p, Settings* settings) {
  if (p.value("--policy-svd-threshold")) {
    settings->policy_svd_threshold =
        parse_double("--policy-svd-threshold", *p.value("--policy-svd-threshold"));
    if (!(settings->policy_svd_threshold >= 0.0) || !(settings->policy_svd_threshold < 1.0))
      throw UsageError("--policy-svd-threshold must be in [0, 1)");
  }
  if (p.value("--value-svd-threshold")) {
    settings->value_svd_threshold =
        parse_double("--value-svd-threshold", *p.value("--value-svd-threshold"));
    if (!(settings->value_svd_threshold >= 0.0) || !(settings->value_svd_threshold < 1.0))
      throw UsageError("--value-svd-threshold must be in [0, 1)");
  }
  const auto positive = [&](const char* name, double* out) {
    if (p.value(name)) {
      *out = parse_double(name, *p.value(name));
      if (!(*out > 0.0) || !std::isfinite(*out))
        throw UsageError(std::string(name) + " must be > 0");
    }
  };
  positive("--relearn-max-frequency", &settings->relearn_max_frequency_radps);
  positive("--relearn-amplitude-scale", &settings->relearn_amplitude_scale);
  positive("--relearn-phase-two", &settings->relearn_phase_two_s);
  positive("--relearn-fl-gain", &settings->relearn_fl_gain_per_s);
  if (settings->relearn_phase_two_s > 19.0)
    throw UsageError("--relearn-phase-two must leave part of the 30 s segment (<= 19 s)");
  if (p.value("--relearn-collection")) {
    settings->relearn_collection = *p.value("--relearn-collection");
    if (settings->relearn_collection != "running" && settings->relearn_collection != "line12" &&
        settings->relearn_collection != "fl")
      throw UsageError("--relearn-collection must be fl, line12 or running");
  }
  if (p.value("--relearn-max-iterations")) {
    const long n = parse_long("--relearn-max-iterations", *p.value("--relearn-max-iterations"));
    if (n < 1 || n > 1000)
      throw UsageError("--relearn-max-iterations must be in 1..1000");
    settings->relearn_max_iterations = static_cast<int>(n);
  }
  settings->relearn_warm = p.has("--relearn-warm");
}

// The output, training and test-run options, then the re-learning ones, checked in order.
Common read_common(const ArgParser& p) {
  Common c;
  c.json = p.has("--json");
  c.csv = p.value("--csv").value_or("");
  if (p.value("--seed")) {
    const long seed = parse_long("--seed", *p.value("--seed"));
    if (seed < 0)
      throw UsageError("--seed must be >= 0");
    c.training.seed = static_cast<std::uint64_t>(seed);
  }
  c.training.plant.input_limits = p.has("--input-limits");
  c.training.plant.load_transfer = p.has("--load-transfer");
  c.settings.policy_constant = !p.has("--drop-policy-constant");
  if (p.value("--start-speed")) {
    c.training.follower_initial_speed_mps =
        parse_double("--start-speed", *p.value("--start-speed"));
    if (!(c.training.follower_initial_speed_mps > 0.0))
      throw UsageError("--start-speed must be > 0");
  }
  if (p.value("--step")) {
    c.settings.step_s = parse_double("--step", *p.value("--step"));
    if (!(c.settings.step_s > 0.0) || c.settings.step_s > 0.01)
      throw UsageError("--step must be in (0, 0.01]");
  }
  read_relearning(p, &c.settings);
  return c;
}

// adpilot follow: runs the --scenario; a failed run is one error line and status 1.
int run_follow(const std::vector<std::string>& args) {
  ArgParser p = follow_parser();
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  if (!p.value("--scenario")) {
    throw UsageError("--scenario is required (circle, mixed, platoon, oscillating, friction)");
  }
  const Common c = read_common(p);
  const std::string s = *p.value("--scenario");
  try {
    if (s == "circle")
      return road_test(c, false);
    if (s == "mixed")
      return road_test(c, true);
    if (s == "platoon")
      return platoon(c);
    if (s == "oscillating")
      return oscillating(c);
    if (s == "friction")
      return friction(c);
  } catch (const std::runtime_error& e) {
    std::cerr << "adpilot follow: error: " << e.what() << "\n";
    return 1;
  }
  throw UsageError("unknown scenario '" + s +
                   "' (expected circle, mixed, platoon, oscillating or friction)");
}

const Registration kRegistration{
    "follow", "car following and platooning (Algorithm 6) in simulation", &run_follow};

}  // namespace
}  // namespace adpilot::cli
