// adpilot study learning: the daemon's learning path from the car's own sensors, once per seed,
// checked against the simulated car (experiments/learning_study.hpp).
#include <ftw.h>
#include <stdlib.h>

#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/experiments/learning_study.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/sim_effects.hpp"

namespace adpilot::cli {
namespace {

ArgParser study_parser() {
  ArgParser p(
      "adpilot study",
      "learning [--seeds N] [--samples N] [--realistic] [--config FILE] [--json] [--keep DIR]",
      "Runs the daemon's learning path (adpilotd --sim: Marvelmind fixes with their noise, the\n"
      "gyro, the raw window, the output-error identification, Algorithm 2 on the smoothed\n"
      "states, the model gate and the guarded trial) once per seed, and checks each result on\n"
      "the simulated car: accepted or refused, ||K - K*|| / ||K*|| (K* the simulated car's\n"
      "optimum at the speed it learned at) and rho(A - B K) on its model (>= 1: the accepted\n"
      "gain would destabilise it). With a servo lag (--realistic) the model has it as a fifth\n"
      "state, and K_best is the 4-entry gain of least cost J on it (J: the cost of eq. (7)\n"
      "summed over the unit initial states); without one K_best = K*. Each gain's distance to\n"
      "K_best and its cost above J(K_best) are printed too.");
  p.add_option("--seeds", "N", "runs with sim.seed 1..N (default 20)");
  p.add_option("--first-seed", "N", "the first seed (default 1)");
  p.add_option("--samples", "N", "control.learning_samples (default 100)");
  p.add_option("--position-noise", "M", "sigma of the fixes in m (default 0.02)");
  p.add_option("--gyro-noise", "RADPS", "sigma of the gyro in rad/s (default 0.01)");
  p.add_option("--config", "FILE", "the simulator configuration (default config/sim.yaml)");
  p.add_option("--keep", "DIR", "keep each run's gain file and windows under DIR (must exist)");
  p.add_flag("--realistic",
             "the simulator's realistic set: servo lag, Fiala tyres, gyro bias, correlated fixes "
             "with dropouts and latency, disturbances (its own sensor noise)");
  p.add_option("--identify", "LIST",
               "what the identification fits (control.identify: c, cf, cr, iz, tau); default "
               "the configuration's");
  p.add_option("--servo-tau", "S",
               "the servo's time constant in the model (control.servo_time_constant_s; 0 = "
               "none); default the configuration's, with --realistic its car's 0.05 s (a bench "
               "measurement, as mass and I_z are)");
  p.add_flag("--json", "one JSON object instead of the table");
  return p;
}

// A whole number option.
long count_option(const ArgParser& p, const std::string& name, const char* fallback) {
  const double v = parse_double(name, p.value(name).value_or(fallback));
  if (!(v == std::floor(v)) || !(std::abs(v) < 1e15)) {
    throw UsageError(name + " must be a whole number");
  }
  return static_cast<long>(v);
}

int remove_entry(const char* path, const struct stat*, int, struct FTW*) {
  return ::remove(path);
}

std::string percent(double v) {
  std::ostringstream s;
  s << std::setprecision(3) << 100.0 * v << " %";
  return s.str();
}

void print_table(const experiments::LearningStudyResult& r,
                 const experiments::LearningStudyOptions& o) {
  std::cout << "learning study: " << o.seeds << " seeds, " << o.samples << " samples, ";
  if (o.realistic) {
    std::cout
        << "the realistic simulated car (K* of the linear model; K_best, J and rho on it with "
           "the servo lag)\n";
  } else {
    std::cout << "fixes sigma " << o.position_noise_m << " m, gyro sigma " << o.gyro_noise_radps
              << " rad/s\n";
  }
  if (!o.identify.empty()) {
    std::cout << "identification fits " << o.identify << "\n";
  }
  if (o.servo_time_constant_s >= 0.0 || o.realistic) {
    std::cout << "servo time constant in the model "
              << (o.servo_time_constant_s >= 0.0 ? o.servo_time_constant_s
                                                 : runtime::realistic::kServoTimeConstantS)
              << " s\n";
  }
  std::cout << "seed  result    attempts  speed (m/s)  |K - K*|/|K*|  |K - Kb|/|Kb|  "
               "J(K)/J(Kb) - 1  rho(A - B K)\n";
  for (const experiments::LearningStudyRun& run : r.runs) {
    std::cout << std::setw(4) << run.seed << "  " << std::setw(8) << std::left
              << (run.accepted ? "accepted" : "refused") << std::right << "  " << std::setw(8)
              << run.attempts << "  " << std::setw(11) << std::setprecision(4) << run.speed_mps
              << "  " << std::setw(13) << percent(run.error) << "  " << std::setw(13)
              << percent(run.error_best) << "  " << std::setw(14) << percent(run.cost_excess)
              << "  " << std::setw(12) << std::setprecision(6) << run.rho
              << (run.destabilising ? "  DESTABILISING" : "")
              << (run.accepted ? "" : "  (" + run.outcome + ")") << "\n";
  }
  std::cout << "accepted " << r.accepted << "/" << r.runs.size() << ", refused " << r.refused
            << ", destabilising " << r.destabilising << "; accepted: median "
            << percent(r.median_error) << ", max " << percent(r.max_error) << "; against K_best: "
            << "median " << percent(r.median_error_best) << ", max " << percent(r.max_error_best)
            << "; cost above J(K_best): median " << percent(r.median_cost_excess) << ", max "
            << percent(r.max_cost_excess) << "\n";
}

void print_json(const experiments::LearningStudyResult& r,
                const experiments::LearningStudyOptions& o) {
  std::string runs = "[";
  for (const experiments::LearningStudyRun& run : r.runs) {
    runs += (runs.size() > 1 ? "," : "") + json::Object()
                                               .num("seed", static_cast<double>(run.seed))
                                               .boolean("accepted", run.accepted)
                                               .num("attempts", run.attempts)
                                               .str("outcome", run.outcome)
                                               .num("speed_mps", run.speed_mps)
                                               .num("relative_error", run.error)
                                               .num("relative_error_best", run.error_best)
                                               .num("cost_excess", run.cost_excess)
                                               .num("rho", run.rho)
                                               .boolean("destabilising", run.destabilising)
                                               .done();
  }
  std::cout << json::Object()
                   .num("seeds", o.seeds)
                   .num("samples", o.samples)
                   .num("position_noise_m", o.position_noise_m)
                   .num("gyro_noise_radps", o.gyro_noise_radps)
                   .boolean("realistic", o.realistic)
                   .str("identify", o.identify)
                   .num("servo_time_constant_s", o.servo_time_constant_s)
                   .num("accepted", r.accepted)
                   .num("refused", r.refused)
                   .num("destabilising", r.destabilising)
                   .num("median_relative_error", r.median_error)
                   .num("max_relative_error", r.max_error)
                   .num("median_relative_error_best", r.median_error_best)
                   .num("max_relative_error_best", r.max_error_best)
                   .num("median_cost_excess", r.median_cost_excess)
                   .num("max_cost_excess", r.max_cost_excess)
                   .raw("runs", runs + "]")
                   .done()
            << "\n";
}

int run_study(const std::vector<std::string>& args) {
  ArgParser p = study_parser();
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1 || p.positionals()[0] != "learning") {
    throw UsageError("expected the study's name: learning");
  }
  experiments::LearningStudyOptions o;
  const long seeds = count_option(p, "--seeds", "20");
  const long first = count_option(p, "--first-seed", "1");
  const long samples = count_option(p, "--samples", "100");
  if (seeds < 1 || seeds > 10000 || first < 0 || samples < 20 || samples > 100000) {
    throw UsageError("--seeds in [1, 10000], --first-seed >= 0, --samples in [20, 100000]");
  }
  o.seeds = static_cast<int>(seeds);
  o.first_seed = static_cast<std::uint64_t>(first);
  o.samples = static_cast<int>(samples);
  o.position_noise_m =
      parse_double("--position-noise", p.value("--position-noise").value_or("0.02"));
  o.gyro_noise_radps = parse_double("--gyro-noise", p.value("--gyro-noise").value_or("0.01"));
  if (!(o.position_noise_m >= 0.0 && o.position_noise_m <= 1.0) ||
      !(o.gyro_noise_radps >= 0.0 && o.gyro_noise_radps <= 10.0)) {
    throw UsageError("--position-noise in [0, 1] m, --gyro-noise in [0, 10] rad/s");
  }
  o.realistic = p.has("--realistic");
  if (p.value("--identify")) {
    o.identify = *p.value("--identify");
  }
  if (p.value("--servo-tau")) {
    o.servo_time_constant_s = parse_double("--servo-tau", *p.value("--servo-tau"));
    if (!(o.servo_time_constant_s >= 0.0 && o.servo_time_constant_s <= 1.0)) {
      throw UsageError("--servo-tau in [0, 1] s");
    }
  }
  if (std::vector<ident::FitParameter> fit;
      !o.identify.empty() && !ident::parse_fit_parameters(o.identify, &fit).empty()) {
    throw UsageError("--identify: " + ident::parse_fit_parameters(o.identify, &fit));
  }
  const runtime::DaemonConfig base =
      runtime::load_daemon_config(p.value("--config").value_or("config/sim.yaml"));
  char dir_template[] = "/tmp/adpilot-study-XXXXXX";
  const bool keep = p.has("--keep");
  if (keep) {
    o.work_dir = *p.value("--keep");
  } else if (const char* dir = mkdtemp(dir_template)) {
    o.work_dir = dir;
  } else {
    std::cerr << "adpilot study: cannot create a temporary directory\n";
    return 1;
  }
  if (!p.has("--json")) {
    std::cerr << "running " << o.seeds << " simulated runs...\n";
  }
  const experiments::LearningStudyResult r = experiments::run_learning_study(base, o);
  if (!keep) {
    nftw(o.work_dir.c_str(), remove_entry, 16, FTW_DEPTH | FTW_PHYS);
  }
  if (p.has("--json")) {
    print_json(r, o);
  } else {
    print_table(r, o);
  }
  return r.destabilising == 0 ? 0 : 1;
}

const Registration kRegistration{
    "study", "learning study: the daemon's learning path per seed, checked on the simulated car",
    &run_study};

}  // namespace
}  // namespace adpilot::cli
