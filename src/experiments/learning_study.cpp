// The learning study (experiments/learning_study.hpp).
#include "adpilot/experiments/learning_study.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "adpilot/math/expm.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/sim/run.hpp"

namespace adpilot::experiments {
namespace {

// One seed's configuration: the car's sensors, the estimator's states, this seed's noise, a
// fresh gain file and window folder (nothing carried over between runs).
runtime::DaemonConfig run_config(const runtime::DaemonConfig& base, const LearningStudyOptions& o,
                                 std::uint64_t seed) {
  runtime::DaemonConfig c = base;
  c.sim->learning_state = runtime::SimConfig::LearningState::kEstimate;
  c.sim->position_noise_m = o.position_noise_m;
  c.sim->gyro_noise_radps = o.gyro_noise_radps;
  if (o.realistic) {
    c.sim->effects = runtime::realistic::realistic_effects();
    c.sim->position_noise_m = runtime::realistic::kPositionNoiseM;
    c.sim->gyro_noise_radps = runtime::realistic::kGyroNoiseRadps;
    c.sim->position_latency_s = runtime::realistic::kPositionLatencyS;
  }
  c.sim->seed = seed;
  c.control.learning_samples = o.samples;
  c.control.feedback = runtime::ControlConfig::Feedback::kState;
  c.control.learn_from = runtime::ControlConfig::LearnFrom::kWindow;
  const std::string dir = o.work_dir + "/seed-" + std::to_string(seed);
  c.storage.gains_path = dir + "/gains.txt";
  c.storage.windows_dir = dir + "/windows";
  c.telemetry.url = "memq://";
  return c;
}

// Enough ticks for three attempts in bin 0 with their trials, after engaging and settling.
std::uint64_t tick_budget(const runtime::DaemonConfig& c) {
  const double ts = c.control.sample_time_s;
  const auto trial = static_cast<std::uint64_t>(std::ceil(c.control.trial.duration_s / ts));
  const auto start = static_cast<std::uint64_t>(std::ceil(4.0 / ts));  // engage + 2 s settling
  return start + 3 * (static_cast<std::uint64_t>(c.control.learning_samples) + trial + 2);
}

// ρ of u = −K·x on the simulated car's linear model at `speed_mps` (exact ZOH at t_s), with a
// servo lag τ as the state δ: ẋ = A_c x + B_c δ, δ̇ = (u − δ)/τ.
double closed_loop_rho(const runtime::DaemonConfig& c, double speed_mps,
                       const Eigen::RowVector4d& k) {
  model::LateralParams car = c.vehicle;
  car.speed_mps = speed_mps;
  const double tau = c.sim->effects.servo_time_constant_s;
  if (!(tau > 0.0)) {
    const model::LateralModel m = model::zoh_lateral_model(car);
    return math::spectral_radius(Eigen::Matrix4d(m.a - m.b * k));
  }
  const model::LateralModel mc = model::continuous_lateral_model(car);
  Eigen::Matrix<double, 6, 6> aug = Eigen::Matrix<double, 6, 6>::Zero();
  aug.topLeftCorner<4, 4>() = mc.a;
  aug.block<4, 1>(0, 4) = mc.b;
  aug(4, 4) = -1.0 / tau;
  aug(4, 5) = 1.0 / tau;
  const Eigen::Matrix<double, 6, 6> e =
      math::expm(Eigen::Matrix<double, 6, 6>(aug * car.sample_time_s));
  Eigen::Matrix<double, 1, 5> k5 = Eigen::Matrix<double, 1, 5>::Zero();
  k5.head<4>() = k;
  const Eigen::Matrix<double, 5, 5> f = e.topLeftCorner<5, 5>() - e.block<5, 1>(0, 5) * k5;
  return math::spectral_radius(Eigen::MatrixXd(f));
}

LearningStudyRun one_run(const runtime::DaemonConfig& base, const LearningStudyOptions& o,
                         std::uint64_t seed) {
  runtime::DaemonConfig c = run_config(base, o, seed);
  const std::string dir = o.work_dir + "/seed-" + std::to_string(seed);
  if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) {
    throw std::runtime_error(dir + ": cannot create the run's folder: " + std::strerror(errno));
  }
  sim::SimRunOptions so;
  so.max_ticks = tick_budget(c);
  // The run must not end (sim.duration_s) before the budget: long windows take minutes.
  c.sim->duration_s =
      std::max(c.sim->duration_s, static_cast<double>(so.max_ticks + 10) * c.control.sample_time_s);
  const sim::SimRunResult r = sim::run_simulation(c, so);
  LearningStudyRun run;
  run.seed = seed;
  if (r.bins.empty()) {
    run.outcome = "no speed bin";
    return run;
  }
  const sim::SimBinReport& b = r.bins[0];
  run.accepted = b.learned;
  run.attempts = b.attempts;
  run.outcome = b.outcome;
  run.speed_mps = b.speed_mps;
  run.error = b.relative_error;
  run.rho = closed_loop_rho(c, b.speed_mps, Eigen::RowVector4d(b.k));
  run.destabilising = run.accepted && !(run.rho < 1.0);
  return run;
}

}  // namespace

double median_error(const std::vector<LearningStudyRun>& runs) {
  std::vector<double> e;
  for (const LearningStudyRun& r : runs) {
    if (r.accepted) {
      e.push_back(r.error);
    }
  }
  if (e.empty()) {
    return 0.0;
  }
  std::sort(e.begin(), e.end());
  const std::size_t n = e.size();
  return n % 2 == 1 ? e[n / 2] : 0.5 * (e[n / 2 - 1] + e[n / 2]);
}

LearningStudyResult run_learning_study(const runtime::DaemonConfig& base,
                                       const LearningStudyOptions& o) {
  if (!base.sim) {
    throw std::invalid_argument("the study needs a configuration with a sim: section");
  }
  if (o.seeds < 1 || o.seeds > 10000 || o.samples < 20 || o.samples > 100000 ||
      !(o.position_noise_m >= 0.0) || !(o.gyro_noise_radps >= 0.0) || o.work_dir.empty()) {
    throw std::invalid_argument(
        "study: seeds in [1, 10000], samples in [20, 100000], noise >= 0 and a work folder");
  }
  LearningStudyResult result;
  for (int i = 0; i < o.seeds; ++i) {
    result.runs.push_back(one_run(base, o, o.first_seed + static_cast<std::uint64_t>(i)));
    const LearningStudyRun& r = result.runs.back();
    result.accepted += r.accepted ? 1 : 0;
    result.refused += r.accepted ? 0 : 1;
    result.destabilising += r.destabilising ? 1 : 0;
    if (r.accepted) {
      result.max_error = std::max(result.max_error, r.error);
    }
  }
  result.median_error = median_error(result.runs);
  return result;
}

}  // namespace adpilot::experiments
