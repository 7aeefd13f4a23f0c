// Closed-loop car-following simulator: Algorithm 6 data collection, platoon runs, friction
// changes with re-learning (report §2.5).
#include "adpilot/experiments/follow_simulation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "adpilot/math/random.hpp"

namespace adpilot::experiments {

namespace {

model::SingleTrackState to_st(const follow::VehicleState& s, double steering_rad) {
  model::SingleTrackState x;
  x << s.x_m, s.y_m, steering_rad, s.speed_mps, s.yaw_rad, s.yaw_rate_radps, s.slip_rad;
  return x;
}

bool finite(const follow::VehicleState& s) {
  return std::isfinite(s.x_m) && std::isfinite(s.y_m) && std::isfinite(s.yaw_rad) &&
         std::isfinite(s.speed_mps) && std::isfinite(s.yaw_rate_radps) && std::isfinite(s.slip_rad);
}

// The follower one lane to the left of its equilibrium point behind `leader` (e = 0).
follow::VehicleState place_behind(const follow::LeaderState& leader,
                                  const follow::FollowerController& c, double lane_offset_m) {
  double steer = 0.0, slip = 0.0;
  if (!c.feedforward_model().feedforward(leader.speed_mps, leader.yaw_rate_radps, &steer, &slip)) {
    slip = 0.0;
  }
  follow::VehicleState f =
      follower_from_errors(leader, follow::ErrorState::Zero(), slip, c.spacing());
  const double course = f.yaw_rad + f.slip_rad;
  f.x_m -= lane_offset_m * std::sin(course);
  f.y_m += lane_offset_m * std::cos(course);
  return f;
}

class MetricsAccumulator {
 public:
  MetricsAccumulator(const follow::Matrix6d& q, const Eigen::Matrix2d& r) : q_(q), r_(r) {}
  void add(double dt, const follow::ErrorState& e, const follow::FollowInput& u_e) {
    const double z2 = e(0) * e(0) + e(1) * e(1);
    m_.cost += dt * (e.dot(q_ * e) + u_e.dot(r_ * u_e));
    m_.z_norm_report += dt * std::sqrt(z2);
    l2_ += dt * z2;
    m_.z_norm_l2 = std::sqrt(l2_);
    m_.input_energy += dt * u_e.squaredNorm();
    m_.max_abs_z = std::max(m_.max_abs_z, std::sqrt(z2));
    m_.max_abs_error = m_.max_abs_error.cwiseMax(e.cwiseAbs());
    m_.final_error = e;
  }
  const FollowerMetrics& metrics() const { return m_; }

 private:
  follow::Matrix6d q_;
  Eigen::Matrix2d r_;
  FollowerMetrics m_;
  double l2_ = 0.0;
};

void push_row(Trace* trace, std::vector<double> row) {
  if (trace) {
    trace->rows.push_back(std::move(row));
  }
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
  const int steps_per_interval = static_cast<int>(std::lround(o.interval_s / o.step_s));
  const double dt = o.step_s;
  const SumOfSines explore1(o.phase_one_amplitude, o.sine_terms, o.max_frequency_radps, o.seed);
  const SumOfSines explore2(o.phase_two_amplitude, o.sine_terms, o.max_frequency_radps,
                            o.seed ^ 0x5DEECE66DULL);
  if (trace && trace->columns.empty()) {
    trace->columns = {"t", "phase", "xL", "yL", "xF", "yF", "vF", "u1", "u2"};
  }
  auto record = [&](int step, int phase, const follow::LeaderState& l,
                    const follow::VehicleState& f, const follow::FollowInput& u) {
    if (trace && step % trace->every_steps == 0) {
      push_row(trace, {*t, double(phase), l.x_m, l.y_m, f.x_m, f.y_m, f.speed_mps, u(0), u(1)});
    }
  };

  // Phase one: (52)–(58) on intervals of steps_per_interval steps.
  const int k1 = static_cast<int>(std::lround(o.phase_one_s / o.interval_s));
  follow::FeedforwardLearner ff(k1);
  int step = 0;
  for (int k = 0; k < k1; ++k) {
    follow::VehicleState s0 = plant.state();
    const Eigen::Vector2d start(s0.yaw_rate_radps, s0.slip_rad);
    follow::FeedforwardRow integral = follow::FeedforwardRow::Zero();
    for (int j = 0; j < steps_per_interval; ++j, ++step) {
      const follow::LeaderState l = leader.at(*t);
      follow::FollowInput u = explore1(*t);
      if (behaviour) {
        const follow::ControlOutput c = behaviour->compute(l, s0);
        if (!c.ok) {
          data.message = "behaviour controller failed during phase one";
          return data;
        }
        u += c.u;
      }
      u = plant.applied(u);
      record(step, 1, l, s0, u);
      plant.step(u, dt);
      *t += dt;
      const follow::VehicleState s1 = plant.state();
      if (!finite(s1)) {
        data.message = "follower state became non-finite during phase one";
        return data;
      }
      // δ is held over the step, the states vary: trapezoid with the held δ at both ends.
      integral +=
          0.5 * dt *
          (follow::feedforward_regressor(s0.speed_mps, s0.yaw_rate_radps, s0.slip_rad, u(1)) +
           follow::feedforward_regressor(s1.speed_mps, s1.yaw_rate_radps, s1.slip_rad, u(1)));
      s0 = s1;
    }
    ff.add_interval(Eigen::Vector2d(s0.yaw_rate_radps, s0.slip_rad) - start, integral);
  }
  data.feedforward = ff.solve(o.phase_one_svd_threshold);
  if (!data.feedforward.ok) {
    data.message = data.feedforward.message;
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

  // Phase two: the integrals of (72) for every interval.
  const int p_count = static_cast<int>(std::lround(o.phase_two_s / o.interval_s));
  data.policy_data = follow::PolicyIterationData(p_count);
  follow::PolicyIntervalAccumulator acc;
  follow::LeaderState l0 = leader.at(*t);
  follow::VehicleState s0 = plant.state();
  follow::ControlOutput c0 = initial.compute(l0, s0);
  for (int p = 0; p < p_count; ++p) {
    if (!c0.ok) {
      data.message = "initial controller failed during phase two";
      return data;
    }
    acc.begin(follow::phi_value(c0.e, l0.speed_mps));
    for (int j = 0; j < steps_per_interval; ++j, ++step) {
      follow::FollowInput u = explore2(*t);
      if (driver) {
        const follow::ControlOutput b = driver->compute(l0, s0);
        if (!b.ok) {
          data.message = "behaviour controller failed during phase two";
          return data;
        }
        u += b.u;
      } else {
        u += c0.u;  // û_d + α_1 + ψ (Alg. 6 line 12)
      }
      u = plant.applied(u);
      record(step, 2, l0, s0, u);
      plant.step(u, dt);
      *t += dt;
      const follow::LeaderState l1 = leader.at(*t);
      const follow::VehicleState s1 = plant.state();
      const follow::ControlOutput c1 = initial.compute(l1, s1);
      if (!finite(s1) || !c1.ok) {
        data.message = "follower state became non-finite during phase two";
        return data;
      }
      acc.add_substep(dt, follow::phi_alpha(c0.e, l0.speed_mps),
                      follow::phi_alpha(c1.e, l1.speed_mps), c0.e, c1.e, u - c0.u_d, c0.u_e,
                      c1.u_e);
      l0 = l1;
      s0 = s1;
      c0 = c1;
    }
    data.policy_data.add_interval(acc, follow::phi_value(c0.e, l0.speed_mps));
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

// ---------------------------------------------------------------------------------------------
namespace {

// The followers at rest in their places: each behind its predecessor as the controller's spacing
// policy wants it, the first one `lane_offset_m` off the path.
std::vector<FollowerPlant> place_platoon(const LeaderTrack& leader,
                                         const follow::FollowerController& controller,
                                         const RunOptions& o) {
  std::vector<FollowerPlant> plants;
  follow::LeaderState pred = leader.at(0.0);
  for (int i = 0; i < o.followers; ++i) {
    const follow::VehicleState f = place_behind(pred, controller, i == 0 ? o.lane_offset_m : 0.0);
    plants.emplace_back(o.plant, f);
    follow::LeaderState next;
    static_cast<follow::VehicleState&>(next) = f;
    next.curvature_1pm = pred.curvature_1pm;
    pred = next;
  }
  return plants;
}

void set_platoon_columns(int n, Trace* trace) {
  trace->columns = {"t", "xL", "yL"};
  for (int i = 1; i <= n; ++i) {
    for (const char* c : {"x", "y", "z1", "z2", "e3", "e4", "e5", "e6", "ue1", "ue2"}) {
      trace->columns.push_back(std::string(c) + std::to_string(i));
    }
  }
}

std::vector<double> platoon_row(double t, const follow::LeaderState& lead,
                                const std::vector<FollowerPlant>& plants,
                                const std::vector<follow::ControlOutput>& outs) {
  std::vector<double> row = {t, lead.x_m, lead.y_m};
  for (std::size_t i = 0; i < plants.size(); ++i) {
    const follow::VehicleState s = plants[i].state();
    row.push_back(s.x_m);
    row.push_back(s.y_m);
    for (int j = 0; j < 6; ++j)
      row.push_back(outs[i].e(j));
    row.push_back(outs[i].u_e(0));
    row.push_back(outs[i].u_e(1));
  }
  return row;
}

}  // namespace

RunResult run_platoon(const LeaderTrack& leader, const follow::FollowerController& controller,
                      const RunOptions& o, Trace* trace) {
  RunResult result;
  if (o.followers < 1 || o.followers > 64) {
    result.message = "followers must be in 1..64";
    return result;
  }
  if (!std::isfinite(o.duration_s) || !(o.duration_s > 0.0) || !std::isfinite(o.step_s) ||
      !(o.step_s > 0.0)) {
    result.message = "duration and step must be finite and > 0";
    return result;
  }
  const int n = o.followers;
  std::vector<FollowerPlant> plants = place_platoon(leader, controller, o);
  std::vector<MetricsAccumulator> metrics(static_cast<std::size_t>(n),
                                          MetricsAccumulator(o.q, o.r));
  std::vector<follow::FollowInput> last_u(static_cast<std::size_t>(n), follow::FollowInput::Zero());
  if (trace) {
    set_platoon_columns(n, trace);
  }
  const int steps = static_cast<int>(std::lround(o.duration_s / o.step_s));
  std::size_t next_change = 0;
  std::vector<follow::ControlOutput> outs(static_cast<std::size_t>(n));
  for (int k = 0; k < steps; ++k) {
    const double t = k * o.step_s;
    while (next_change < o.friction_schedule.size() &&
           o.friction_schedule[next_change].first <= t) {
      for (auto& p : plants)
        p.set_friction_scale(o.friction_schedule[next_change].second);
      ++next_change;
    }
    const follow::LeaderState lead = leader.at(t);
    follow::LeaderState l = lead;
    for (int i = 0; i < n; ++i) {
      const follow::VehicleState s = plants[i].state();
      outs[i] = controller.compute(l, s);
      if (!outs[i].ok) {
        result.message = "controller failed (non-finite state or singular ĝ) for follower " +
                         std::to_string(i + 1) + " at t = " + std::to_string(t) + " s";
        return result;
      }
      metrics[i].add(o.step_s, outs[i].e, outs[i].u_e);
      // The next car hears this one (V2V): its state, last acceleration and the curvature.
      follow::LeaderState next;
      static_cast<follow::VehicleState&>(next) = s;
      next.accel_mps2 = last_u[i](0);
      next.curvature_1pm = l.curvature_1pm;
      l = next;
    }
    if (trace && k % trace->every_steps == 0) {
      push_row(trace, platoon_row(t, lead, plants, outs));
    }
    for (int i = 0; i < n; ++i) {
      last_u[i] = plants[i].applied(outs[i].u);
      plants[i].step(outs[i].u, o.step_s);
      if (!finite(plants[i].state())) {
        result.message =
            "follower " + std::to_string(i + 1) + " diverged at t = " + std::to_string(t) + " s";
        return result;
      }
    }
  }
  for (const auto& m : metrics)
    result.followers.push_back(m.metrics());
  result.ok = true;
  return result;
}

// ---------------------------------------------------------------------------------------------
namespace {

// Fig. 29's two cars on the same road through a friction schedule: `adaptive` re-learns at the
// start of each segment (Algorithm 6 on the fly, then a watched trial with revert), `fixed` keeps
// the initial controller.
class FrictionRun {
 public:
  FrictionRun(const LeaderTrack& leader, const follow::FollowerController& initial,
              const TrainingOptions& training, const follow::PolicyIterationOptions& pi,
              const RunOptions& o, Trace* trace)
      : leader_(leader),
        initial_(initial),
        training_(training),
        pi_(pi),
        o_(o),
        trace_(trace),
        adaptive_(o.plant, place_behind(leader.at(0.0), initial, 0.0)),
        fixed_(o.plant, place_behind(leader.at(0.0), initial, 0.0)),
        current_(initial) {}

  // One segment; empty when it ran to its end, else why the run stops.
  std::string segment(FrictionSegment& s) {
    adaptive_.set_friction_scale(s.friction_scale);
    fixed_.set_friction_scale(s.friction_scale);
    double t = s.start_s;
    Trial trial{current_, adaptive_};
    const double learn_span = training_.phase_one_s + training_.phase_two_s;
    if (s.start_s + learn_span < s.end_s) {
      if (std::string e = relearn(s, t, trial); !e.empty()) {
        return e;
      }
    }
    if (!drive_fixed(s.start_s, t)) {
      return "fixed controller failed";
    }
    return drive(s, t, trial);
  }

 private:
  // The controller that ran before a re-learned one, and the unchanged car that shows what the
  // old controller would have done from the same start.
  struct Trial {
    follow::FollowerController previous;
    FollowerPlant probe;
    bool updated = false;
    bool on_trial = false;  // a replaced controller is watched until the segment ends
  };

  // The fixed car drives the collection window too, without exploration.
  bool drive_fixed(double from, double to) {
    for (double tt = from; tt < to - 0.5 * o_.step_s; tt += o_.step_s) {
      const follow::ControlOutput c = initial_.compute(leader_.at(tt), fixed_.state());
      if (!c.ok) {
        return false;
      }
      fixed_.step(c.u, o_.step_s);
    }
    return true;
  }

  // Collects on the fly from t (advanced to the end of the collection) and learns; a converged
  // result replaces the controller on trial.
  std::string relearn(FrictionSegment& s, double& t, Trial& trial) {
    TrainingData d = collect_on_the_fly(training_, leader_, adaptive_, &t, current_, nullptr);
    if (!d.ok) {
      return "re-learning at t = " + std::to_string(s.start_s) + " s: " + d.message;
    }
    follow::PolicyIterationOptions pi_now = pi_;
    if (current_.learned()) {
      pi_now.policy_prior = current_.weights();  // directions the new data do not excite
    }
    const follow::PolicyIterationResult r = learn_policy(d.policy_data, pi_now);
    s.relearned_at_s = t;
    s.iterations = r.iterations;
    s.converged = r.converged;
    s.rank = r.rank;
    s.unknowns = r.unknowns;
    s.value_rank = r.value_rank;
    s.policy_rank = r.policy_rank;
    s.condition = r.condition;
    s.policy_condition = r.policy_condition;
    trial.updated = true;
    if (r.ok && r.converged) {
      trial.previous = current_;
      current_ = follow::FollowerController(d.feedforward.model, initial_.spacing(), r.mu);
      trial.on_trial = true;
    } else {
      s.relearn_message = r.message.empty() ? "not converged" : r.message;
    }
    trial.probe = adaptive_;
    return {};
  }

  // Drives both cars (and the probe) to the segment's end, watching a controller on trial.
  std::string drive(FrictionSegment& s, double t, Trial& trial) {
    MetricsAccumulator after(o_.q, o_.r), same(o_.q, o_.r), same_start(o_.q, o_.r);
    double limit_z_m = o_.revert_z_m, limit_e3_rad = o_.revert_e3_rad;
    if (trial.on_trial) {
      const follow::ControlOutput c0 = current_.compute(leader_.at(t), adaptive_.state());
      if (c0.ok) {
        limit_z_m += c0.e.head<2>().norm();
        limit_e3_rad += std::abs(c0.e(2));
      }
      s.trial_limit_z_m = limit_z_m;
      s.trial_limit_e3_rad = limit_e3_rad;
    }
    for (int k = 0; t < s.end_s - 0.5 * o_.step_s; t += o_.step_s, ++k) {
      const follow::LeaderState l = leader_.at(t);
      follow::ControlOutput c = current_.compute(l, adaptive_.state());
      if (trial.on_trial &&
          (!c.ok || !(c.e.head<2>().norm() <= limit_z_m) || !(std::abs(c.e(2)) <= limit_e3_rad))) {
        // The trial failed: back to the controller that ran before (failure policy: a learned
        // controller is used only while it behaves).
        current_ = trial.previous;
        trial.on_trial = false;
        s.reverted_at_s = t;
        s.relearn_message =
            "reverted at t = " + std::to_string(t) + " s (|z| or |e3| over the limit)";
        c = current_.compute(l, adaptive_.state());
      }
      const follow::ControlOutput cf = initial_.compute(l, fixed_.state());
      const follow::ControlOutput cp =
          trial.updated ? initial_.compute(l, trial.probe.state()) : cf;
      if (!c.ok || !cf.ok || !cp.ok) {
        return "controller failed at t = " + std::to_string(t) + " s";
      }
      if (trial.updated) {
        after.add(o_.step_s, c.e, c.u_e);
        same.add(o_.step_s, cf.e, cf.u_e);
        same_start.add(o_.step_s, cp.e, cp.u_e);
        trial.probe.step(cp.u, o_.step_s);
      }
      if (trace_ && k % trace_->every_steps == 0) {
        push_row(trace_, {t, s.friction_scale, c.e(0), c.e(1), c.e(2), c.e(3), c.e(4), c.e(5),
                          cf.e(0), cf.e(1)});
      }
      adaptive_.step(c.u, o_.step_s);
      fixed_.step(cf.u, o_.step_s);
      if (!finite(adaptive_.state()) || !finite(fixed_.state()) || !finite(trial.probe.state())) {
        return "a follower diverged at t = " + std::to_string(t) + " s";
      }
    }
    s.after_update = after.metrics();
    s.same_window_no_update = same.metrics();
    s.same_start_fixed = same_start.metrics();
    return {};
  }

  const LeaderTrack& leader_;
  const follow::FollowerController& initial_;
  const TrainingOptions& training_;
  const follow::PolicyIterationOptions& pi_;
  const RunOptions& o_;
  Trace* trace_;
  FollowerPlant adaptive_;
  FollowerPlant fixed_;
  follow::FollowerController current_;
};

}  // namespace

FrictionResult run_friction(const LeaderTrack& leader, const follow::FollowerController& initial,
                            const TrainingOptions& training,
                            const follow::PolicyIterationOptions& pi, const RunOptions& o,
                            Trace* trace) {
  FrictionResult result;
  if (o.friction_schedule.empty()) {
    result.message = "friction schedule is empty";
    return result;
  }
  if (trace) {
    trace->columns = {"t", "mu_scale", "z1", "z2", "e3", "e4", "e5", "e6", "fixed_z1", "fixed_z2"};
  }
  FrictionRun run(leader, initial, training, pi, o, trace);
  for (std::size_t seg = 0; seg < o.friction_schedule.size(); ++seg) {
    FrictionSegment s;
    s.start_s = o.friction_schedule[seg].first;
    s.end_s =
        seg + 1 < o.friction_schedule.size() ? o.friction_schedule[seg + 1].first : o.duration_s;
    s.friction_scale = o.friction_schedule[seg].second;
    if (std::string e = run.segment(s); !e.empty()) {
      result.message = e;
      return result;
    }
    result.segments.push_back(s);
  }
  result.ok = true;
  return result;
}

}  // namespace adpilot::experiments
