// Closed-loop car-following simulator (report §2.5): the follower plant, the leader's track, the
// exploration signal and Algorithm 6's data collection. The platoon and friction runs are
// follow_runs.cpp.
#include "adpilot/experiments/follow_simulation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "adpilot/math/random.hpp"
#include "follow_sim_detail.hpp"

namespace adpilot::experiments {

using detail::finite;
using detail::push_row;

namespace {

model::SingleTrackState to_st(const follow::VehicleState& s, double steering_rad) {
  model::SingleTrackState x;
  x << s.x_m, s.y_m, steering_rad, s.speed_mps, s.yaw_rad, s.yaw_rate_radps, s.slip_rad;
  return x;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
FollowerPlant::FollowerPlant(const PlantOptions& options, const follow::VehicleState& initial)
    : options_(options), params_(options.params) {
  if (*model::validate(options.params) != '\0') {
    throw std::invalid_argument(std::string("plant parameters: ") +
                                model::validate(options.params));
  }
  if (!finite(initial)) {
    throw std::invalid_argument("initial follower state must be finite");
  }
  if (!options.input_limits) {
    // Open the package's acceleration constraint (speed limits and a_max) wide.
    params_.accel_max_mps2 = 1e9;
    params_.switching_speed_mps = 1e9;
    params_.speed_min_mps = -1e9;
    params_.speed_max_mps = 1e9;
  }
  if (!options.load_transfer) {
    params_.cg_height_m = 0.0;
  }
  set_friction_scale(options.friction_scale);
  x_ = to_st(initial, 0.0);
}

void FollowerPlant::set_friction_scale(double scale) {
  if (!std::isfinite(scale) || !(scale > 0.0)) {
    throw std::invalid_argument("friction scale must be finite and > 0");
  }
  params_.friction = options_.params.friction * scale;
}

follow::FollowInput FollowerPlant::applied(const follow::FollowInput& u) const {
  follow::FollowInput a = u;
  if (options_.input_limits) {
    a(0) = model::constrain_acceleration(params_, x_(3), a(0));
    a(1) = std::clamp(a(1), params_.steering_min_rad, params_.steering_max_rad);
  }
  return a;
}

void FollowerPlant::step(const follow::FollowInput& u_in, double dt_s) {
  const follow::FollowInput u = applied(u_in);
  x_(2) = u(1);  // the steering angle is the input (x3 := δ, ẋ3 unused)
  const model::SingleTrackInput st_u(0.0, u(0));
  const auto c = model::reduced_coefficients(params_);
  const double v = std::max(std::abs(x_(3)), params_.low_speed_threshold_mps);
  const double stiffness = (std::abs(c.lambda1) + std::abs(c.theta2)) / v;
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s * stiffness / 1.5)));
  const double h = dt_s / n;
  for (int i = 0; i < n; ++i) {
    const auto k1 = model::single_track_derivative(params_, x_, st_u);
    const auto k2 = model::single_track_derivative(params_, x_ + 0.5 * h * k1, st_u);
    const auto k3 = model::single_track_derivative(params_, x_ + 0.5 * h * k2, st_u);
    const auto k4 = model::single_track_derivative(params_, x_ + h * k3, st_u);
    x_ += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    x_(2) = u(1);
  }
}

follow::VehicleState FollowerPlant::state() const {
  follow::VehicleState s;
  s.x_m = x_(0);
  s.y_m = x_(1);
  s.speed_mps = x_(3);
  s.yaw_rad = x_(4);
  s.yaw_rate_radps = x_(5);
  s.slip_rad = x_(6);
  return s;
}

// ---------------------------------------------------------------------------------------------
double SpeedProfile::speed(double t) const {
  return mean_mps + amplitude_mps * std::sin(angular_frequency_radps * t);
}
double SpeedProfile::accel(double t) const {
  return amplitude_mps * angular_frequency_radps * std::cos(angular_frequency_radps * t);
}
double SpeedProfile::distance(double t) const {
  if (angular_frequency_radps == 0.0) {
    return mean_mps * t;
  }
  return mean_mps * t +
         amplitude_mps / angular_frequency_radps * (1.0 - std::cos(angular_frequency_radps * t));
}

LeaderTrack::LeaderTrack(follow::Path path, SpeedProfile speed, double start_s_m)
    : path_(std::move(path)), speed_(speed), start_s_m_(start_s_m) {
  if (!std::isfinite(speed.mean_mps) || !std::isfinite(speed.amplitude_mps) ||
      !std::isfinite(speed.angular_frequency_radps) || !std::isfinite(start_s_m)) {
    throw std::invalid_argument("leader speed profile must be finite");
  }
}

follow::LeaderState LeaderTrack::at(double t) const {
  const follow::PathPose p = path_.pose_at(start_s_m_ + speed_.distance(t));
  follow::LeaderState l;
  l.x_m = p.x_m;
  l.y_m = p.y_m;
  l.yaw_rad = p.heading_rad;
  l.speed_mps = speed_.speed(t);
  l.yaw_rate_radps = l.speed_mps * p.curvature_1pm;
  l.slip_rad = 0.0;
  l.accel_mps2 = speed_.accel(t);
  l.curvature_1pm = p.curvature_1pm;
  return l;
}

// ---------------------------------------------------------------------------------------------
SumOfSines::SumOfSines(const Eigen::Vector2d& amplitude, int terms, double max_frequency_radps,
                       std::uint64_t seed)
    : amplitude_(amplitude) {
  if (terms < 1 || !std::isfinite(max_frequency_radps) || !(max_frequency_radps > 0.0) ||
      !amplitude.allFinite()) {
    throw std::invalid_argument("exploration needs terms >= 1, finite amplitudes, w_max > 0");
  }
  math::Random rng(seed);
  for (auto& w : w_) {
    w.resize(static_cast<std::size_t>(terms));
    for (double& wl : w) {
      wl = rng.uniform(-max_frequency_radps, max_frequency_radps);
    }
  }
}

follow::FollowInput SumOfSines::operator()(double t) const {
  follow::FollowInput u;
  for (int j = 0; j < 2; ++j) {
    double s = 0.0;
    for (double w : w_[j]) {
      s += std::sin(w * t);
    }
    u(j) = amplitude_(j) * s;
  }
  return u;
}

// ---------------------------------------------------------------------------------------------
std::string validate(const TrainingOptions& o) {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(o.radius_m))
    return "training radius must be > 0";
  if (!pos(o.leader_speed_mps))
    return "training leader speed must be > 0";
  if (!std::isfinite(o.lane_offset_m))
    return "lane offset must be finite";
  if (!pos(o.interval_s) || !pos(o.step_s))
    return "interval and step must be > 0";
  const double ratio = o.interval_s / o.step_s;
  if (std::abs(ratio - std::round(ratio)) > 1e-9 || ratio < 1.0)
    return "interval must be a whole number of steps";
  if (!pos(o.phase_one_s) || !pos(o.phase_two_s))
    return "phase durations must be > 0";
  if (!o.phase_one_amplitude.allFinite() || !o.phase_two_amplitude.allFinite())
    return "exploration amplitudes must be finite";
  if (o.sine_terms < 1 || o.sine_terms > 100000)
    return "sine terms must be in 1..100000";
  if (!pos(o.max_frequency_radps))
    return "maximum exploration frequency must be > 0";
  if (!pos(o.initial_gain_per_s))
    return "initial controller gain must be > 0";
  if (!pos(o.spacing.standstill_m) || !pos(o.spacing.headway_s))
    return "spacing policy needs d_s > 0 and t_s > 0";
  return "";
}

namespace {

// One collection's shared state: the plant driven from *t, the trace, the step counter.
struct Collection {
  const TrainingOptions& o;
  const LeaderTrack& leader;
  FollowerPlant& plant;
  double* t;
  Trace* trace;
  int steps_per_interval = 0;
  double dt = 0.0;
  int step = 0;

  void record(int phase, const follow::LeaderState& l, const follow::VehicleState& f,
              const follow::FollowInput& u) const {
    if (trace && step % trace->every_steps == 0) {
      push_row(trace, {*t, double(phase), l.x_m, l.y_m, f.x_m, f.y_m, f.speed_mps, u(0), u(1)});
    }
  }
};

// Phase one: (52)–(58) on intervals of steps_per_interval steps, then the feedforward fit.
bool phase_one(Collection& c, const SumOfSines& explore,
               const follow::FollowerController* behaviour, TrainingData& data) {
  const TrainingOptions& o = c.o;
  const int k1 = static_cast<int>(std::lround(o.phase_one_s / o.interval_s));
  follow::FeedforwardLearner ff(k1);
  for (int k = 0; k < k1; ++k) {
    follow::VehicleState s0 = c.plant.state();
    const Eigen::Vector2d start(s0.yaw_rate_radps, s0.slip_rad);
    follow::FeedforwardRow integral = follow::FeedforwardRow::Zero();
    for (int j = 0; j < c.steps_per_interval; ++j, ++c.step) {
      const follow::LeaderState l = c.leader.at(*c.t);
      follow::FollowInput u = explore(*c.t);
      if (behaviour) {
        const follow::ControlOutput out = behaviour->compute(l, s0);
        if (!out.ok) {
          data.message = "behaviour controller failed during phase one";
          return false;
        }
        u += out.u;
      }
      u = c.plant.applied(u);
      c.record(1, l, s0, u);
      c.plant.step(u, c.dt);
      *c.t += c.dt;
      const follow::VehicleState s1 = c.plant.state();
      if (!finite(s1)) {
        data.message = "follower state became non-finite during phase one";
        return false;
      }
      // δ is held over the step, the states vary: trapezoid with the held δ at both ends.
      integral +=
          0.5 * c.dt *
          (follow::feedforward_regressor(s0.speed_mps, s0.yaw_rate_radps, s0.slip_rad, u(1)) +
           follow::feedforward_regressor(s1.speed_mps, s1.yaw_rate_radps, s1.slip_rad, u(1)));
      s0 = s1;
    }
    ff.add_interval(Eigen::Vector2d(s0.yaw_rate_radps, s0.slip_rad) - start, integral);
  }
  data.feedforward = ff.solve(o.phase_one_svd_threshold);
  if (!data.feedforward.ok) {
    data.message = data.feedforward.message;
    return false;
  }
  return true;
}

// Phase two: the integrals of (72) for every interval, α_1 = `initial`, driven by `driver`
// (null: û_d + α_1 + ψ, Alg. 6 line 12).
bool phase_two(Collection& c, const SumOfSines& explore, const follow::FollowerController& initial,
               const follow::FollowerController* driver, TrainingData& data) {
  const TrainingOptions& o = c.o;
  const int p_count = static_cast<int>(std::lround(o.phase_two_s / o.interval_s));
  data.policy_data = follow::PolicyIterationData(p_count);
  follow::PolicyIntervalAccumulator acc;
  follow::LeaderState l0 = c.leader.at(*c.t);
  follow::VehicleState s0 = c.plant.state();
  follow::ControlOutput c0 = initial.compute(l0, s0);
  for (int p = 0; p < p_count; ++p) {
    if (!c0.ok) {
      data.message = "initial controller failed during phase two";
      return false;
    }
    acc.begin(follow::phi_value(c0.e, l0.speed_mps));
    for (int j = 0; j < c.steps_per_interval; ++j, ++c.step) {
      follow::FollowInput u = explore(*c.t);
      if (driver) {
        const follow::ControlOutput b = driver->compute(l0, s0);
        if (!b.ok) {
          data.message = "behaviour controller failed during phase two";
          return false;
        }
        u += b.u;
      } else {
        u += c0.u;  // û_d + α_1 + ψ (Alg. 6 line 12)
      }
      u = c.plant.applied(u);
      c.record(2, l0, s0, u);
      c.plant.step(u, c.dt);
      *c.t += c.dt;
      const follow::LeaderState l1 = c.leader.at(*c.t);
      const follow::VehicleState s1 = c.plant.state();
      const follow::ControlOutput c1 = initial.compute(l1, s1);
      if (!finite(s1) || !c1.ok) {
        data.message = "follower state became non-finite during phase two";
        return false;
      }
      acc.add_substep(c.dt, follow::phi_alpha(c0.e, l0.speed_mps),
                      follow::phi_alpha(c1.e, l1.speed_mps), c0.e, c1.e, u - c0.u_d, c0.u_e,
                      c1.u_e);
      l0 = l1;
      s0 = s1;
      c0 = c1;
    }
    data.policy_data.add_interval(acc, follow::phi_value(c0.e, l0.speed_mps));
  }
  return true;
}

// Phase one and phase two on (leader, plant) from *t. `behaviour` null: phase one with the
// exploration alone and phase two with the new û_d + α_1 (Algorithm 6 from scratch).
TrainingData collect(const TrainingOptions& o, const LeaderTrack& leader, FollowerPlant& plant,
                     double* t, const follow::FollowerController* behaviour, Trace* trace) {
  TrainingData data;
  const std::string bad = validate(o);
  if (!bad.empty()) {
    data.message = bad;
    return data;
  }
  const SumOfSines explore1(o.phase_one_amplitude, o.sine_terms, o.max_frequency_radps, o.seed);
  const SumOfSines explore2(o.phase_two_amplitude, o.sine_terms, o.max_frequency_radps,
                            o.seed ^ 0x5DEECE66DULL);
  if (trace && trace->columns.empty()) {
    trace->columns = {"t", "phase", "xL", "yL", "xF", "yF", "vF", "u1", "u2"};
  }
  Collection c{o, leader, plant, t, trace};
  c.steps_per_interval = static_cast<int>(std::lround(o.interval_s / o.step_s));
  c.dt = o.step_s;
  if (!phase_one(c, explore1, behaviour, data)) {
    return data;
  }
  data.initial = follow::FeedbackLinearisation{data.feedforward.model, o.initial_gain_per_s};
  // With on_the_fly_warm_start, re-learning starts policy iteration from the running (learned,
  // admissible) policy with the new feedforward; otherwise (and from scratch) α_1 is the
  // feedback linearisation with the new estimates. Phase two is driven by `driver`
  // (TrainingOptions::on_the_fly_behaviour): off-policy, only the excitation depends on it.
  const follow::FollowerController initial =
      behaviour && behaviour->learned() && o.on_the_fly_warm_start
          ? follow::FollowerController(data.feedforward.model, o.spacing, behaviour->weights())
          : follow::FollowerController(data.feedforward.model, o.spacing, data.initial);
  const follow::FollowerController linearising(data.feedforward.model, o.spacing, data.initial);
  const follow::FollowerController* driver = behaviour;
  if (behaviour && o.on_the_fly_behaviour == TrainingOptions::Behaviour::line12) {
    driver = &initial;
  } else if (behaviour &&
             o.on_the_fly_behaviour == TrainingOptions::Behaviour::feedback_linearisation) {
    driver = &linearising;
  }
  if (!phase_two(c, explore2, initial, driver, data)) {
    return data;
  }
  data.end_time_s = *t;
  data.ok = true;
  return data;
}

}  // namespace

TrainingData collect_training_data(const TrainingOptions& o, Trace* trace) {
  const std::string bad = validate(o);
  if (!bad.empty()) {
    TrainingData d;
    d.message = bad;
    return d;
  }
  const LeaderTrack leader(follow::circle_path(50.0, 50.0, o.radius_m),
                           SpeedProfile{o.leader_speed_mps});
  const follow::LeaderState l0 = leader.at(0.0);
  // Start on the equilibrium point of the model-free geometry (β_d = 0), one lane inside.
  follow::VehicleState f = follower_from_errors(l0, follow::ErrorState::Zero(), 0.0, o.spacing);
  const double course = f.yaw_rad + f.slip_rad;
  f.x_m -= o.lane_offset_m * std::sin(course);
  f.y_m += o.lane_offset_m * std::cos(course);
  f.yaw_rate_radps = l0.yaw_rate_radps;
  if (o.follower_initial_speed_mps > 0.0) {
    f.speed_mps = o.follower_initial_speed_mps;
  }
  FollowerPlant plant(o.plant, f);
  double t = 0.0;
  return collect(o, leader, plant, &t, nullptr, trace);
}

TrainingOptions relearning_options(const TrainingOptions& training) {
  TrainingOptions o = training;
  o.on_the_fly_behaviour = TrainingOptions::Behaviour::feedback_linearisation;
  o.initial_gain_per_s = 2.0;
  o.phase_two_amplitude *= 0.5;
  o.on_the_fly_warm_start = false;
  return o;
}

TrainingData collect_on_the_fly(const TrainingOptions& o, const LeaderTrack& leader,
                                FollowerPlant& plant, double* t_s,
                                const follow::FollowerController& behaviour, Trace* trace) {
  return collect(o, leader, plant, t_s, &behaviour, trace);
}

}  // namespace adpilot::experiments
