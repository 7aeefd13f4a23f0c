// adpilot follow's scenarios (the report's §2.5, Figs. 24–29): each trains Algorithm 6 on the
// circle, runs its test, prints the result (text or --json) and writes the --csv trace. A failed
// run throws std::runtime_error.
#pragma once

#include <string>

#include "adpilot/experiments/follow_simulation.hpp"

namespace adpilot::cli::follow_cli {

// The run's numerical settings, from the command line (defaults: the report's experiments).
struct Settings {
  bool policy_constant = true;  // --drop-policy-constant clears it
  double step_s = 0.0005;
  double value_svd_threshold = 1e-10;  // friction re-learning, PolicyIterationOptions
  double policy_svd_threshold = 1e-6;
  // Friction re-learning: overrides of experiments::relearning_options (for the measurements in its
  // comment); <= 0 / empty: as relearning_options.
  double relearn_max_frequency_radps = -1.0;
  double relearn_amplitude_scale = -1.0;  // phase-two ψ = this × the training's m_j
  double relearn_phase_two_s = -1.0;
  std::string relearn_collection;  // running | line12 | fl
  int relearn_max_iterations = 100;
  bool relearn_warm = false;
  double relearn_fl_gain_per_s = -1.0;  // k of the collection's feedback linearisation
};

// What every scenario takes.
struct Common {
  Settings settings;
  experiments::TrainingOptions training;
  bool json = false;
  std::string csv;
};

// circle (Fig. 24) and mixed (Fig. 25): the initial against the learned controller on one road.
int road_test(const Common& c, bool mixed);
int platoon(const Common& c);
int oscillating(const Common& c);
int friction(const Common& c);

}  // namespace adpilot::cli::follow_cli
