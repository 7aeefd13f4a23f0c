// The learning study (experiments/learning_study.hpp).
#include "adpilot/experiments/learning_study.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/partial_state_gain.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/sim_effects.hpp"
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
  if (!o.identify.empty()) {
    if (const std::string e = ident::parse_fit_parameters(o.identify, &c.identification.fit);
        !e.empty()) {
      throw std::invalid_argument("study: identify: " + e);
    }
  }
  if (o.servo_time_constant_s >= 0.0) {
    c.identification.servo_time_constant_s = o.servo_time_constant_s;
  } else if (o.realistic) {
    // The realistic car's servo, measured on the bench as mass and I_z are.
    c.identification.servo_time_constant_s = runtime::realistic::kServoTimeConstantS;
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
  // Each attempt: its samples, at most a trial's length waiting for the car to come inside half
  // the envelope (gain_trial.hpp), the trial.
  return start + 3 * (static_cast<std::uint64_t>(c.control.learning_samples) + 2 * trial + 2);
}

// The plant a gain is judged on (closed_loop_cost()): z_{k+1} = F z_k + G u_k with z = x, or
// z = (x, δ) with the servo lag τ: ẋ = A_c x + B_c δ, δ̇ = (u − δ)/τ, exact ZOH at t_s.
struct JudgedPlant {
  Eigen::MatrixXd f, g;
};

JudgedPlant judged_plant(const runtime::DaemonConfig& c, double speed_mps) {
  model::LateralParams car = c.vehicle;
  car.speed_mps = speed_mps;
  car.sample_time_s = c.control.sample_time_s;
  const double tau = c.sim->effects.servo_time_constant_s;
  JudgedPlant p;
  if (!(tau > 0.0)) {
    const model::LateralModel m = model::zoh_lateral_model(car);
    p.f = m.a;
    p.g = m.b;
    return p;
  }
  const model::ServoLateralModel m = model::zoh_servo_lateral_model(car, tau);
  p.f = m.a;
  p.g = m.b;
  return p;
}

// K on x as the plant's feedback row (zero on the servo state).
Eigen::RowVectorXd plant_gain(const JudgedPlant& p, const Eigen::RowVector4d& k) {
  Eigen::RowVectorXd kz = Eigen::RowVectorXd::Zero(p.f.rows());
  kz.head<4>() = k;
  return kz;
}

// ρ of u = −K·x on the judged plant.
double closed_loop_rho(const runtime::DaemonConfig& c, double speed_mps,
                       const Eigen::RowVector4d& k) {
  const JudgedPlant p = judged_plant(c, speed_mps);
  return math::spectral_radius(Eigen::MatrixXd(p.f - p.g * plant_gain(p, k)));
}

double relative(const Eigen::RowVector4d& a, const Eigen::RowVector4d& b) {
  return (a - b).norm() / b.norm();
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
  if (!run.accepted) {
    // Why a run did not learn is often elsewhere in the run: say how it ended and its last fault.
    const std::string* last_fault = nullptr;
    for (const std::string& line : r.log) {
      if (line.find("FAULT") != std::string::npos) {
        last_fault = &line;
      }
    }
    if (last_fault != nullptr) {
      run.outcome += "; last fault: " + *last_fault;
    }
    if (r.daemon.exit_code != 0) {
      run.outcome +=
          "; the run ended after " + std::to_string(r.daemon.ticks) + " ticks: " + r.daemon.reason;
    }
  }
  run.speed_mps = b.speed_mps;
  run.error = b.relative_error;
  const Eigen::RowVector4d k(b.k);
  run.rho = closed_loop_rho(c, b.speed_mps, k);
  run.destabilising = run.accepted && !(run.rho < 1.0);
  const Eigen::RowVector4d best = best_gain(c, b.speed_mps);
  run.error_best = relative(k, best);
  run.cost_excess =
      closed_loop_cost(c, b.speed_mps, k) / closed_loop_cost(c, b.speed_mps, best) - 1.0;
  return run;
}

// The median of the accepted runs' values of `field`.
double median_of(const std::vector<LearningStudyRun>& runs, double LearningStudyRun::*field) {
  std::vector<double> e;
  for (const LearningStudyRun& r : runs) {
    if (r.accepted) {
      e.push_back(r.*field);
    }
  }
  if (e.empty()) {
    return 0.0;
  }
  std::sort(e.begin(), e.end());
  const std::size_t n = e.size();
  return n % 2 == 1 ? e[n / 2] : 0.5 * (e[n / 2 - 1] + e[n / 2]);
}

}  // namespace

double median_error(const std::vector<LearningStudyRun>& runs) {
  return median_of(runs, &LearningStudyRun::error);
}

double closed_loop_cost(const runtime::DaemonConfig& c, double speed_mps,
                        const Eigen::RowVector4d& k) {
  const JudgedPlant p = judged_plant(c, speed_mps);
  return math::partial_state_cost(p.f, p.g, Eigen::MatrixXd(c.control.q_diag.asDiagonal()),
                                  c.control.r, k);
}

Eigen::RowVector4d best_gain(const runtime::DaemonConfig& c, double speed_mps, int* iterations) {
  const JudgedPlant p = judged_plant(c, speed_mps);
  // From K* of the linear model.
  const math::PartialStateGain best =
      math::best_partial_state_gain(p.f, p.g, Eigen::MatrixXd(c.control.q_diag.asDiagonal()),
                                    c.control.r, sim::model_optimal_gain(c, speed_mps));
  if (iterations != nullptr) {
    *iterations = best.iterations;
  }
  return best.k;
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
      result.max_error_best = std::max(result.max_error_best, r.error_best);
      result.max_cost_excess = std::max(result.max_cost_excess, r.cost_excess);
    }
  }
  result.median_error = median_error(result.runs);
  result.median_error_best = median_of(result.runs, &LearningStudyRun::error_best);
  result.median_cost_excess = median_of(result.runs, &LearningStudyRun::cost_excess);
  return result;
}

}  // namespace adpilot::experiments
