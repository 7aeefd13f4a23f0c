// Section readers of the configuration (config_reader.hpp): control, safety, depth, platoon,
// estimator.
#include <stdexcept>

#include "adpilot/adp/initial_gain.hpp"
#include "adpilot/math/constants.hpp"
#include "config_reader.hpp"

using adpilot::math::kPi;

namespace adpilot::runtime::config {

namespace {

// control.output_feedback: K~0 (eq. (25) gives it from K0 otherwise) and Algorithm 4's settings.
void read_output_feedback(const Reader& r, const YAML::Node& ctl, ControlConfig& k) {
  const std::string p = "control";
  const std::string op = "control.output_feedback";
  const YAML::Node of = r.map(ctl, p, "output_feedback",
                              {"k0", "epsilon", "max_iterations", "rank_tolerance"}, false);
  OutputFeedbackConfig& o = k.output_feedback;
  if (has(of, "k0")) {
    const auto v = r.reals(of, op, "k0", OutputFeedbackConfig::kGainSize, -1e6, 1e6);
    for (int i = 0; i < OutputFeedbackConfig::kGainSize; ++i) {
      o.k0(0, i) = v[static_cast<std::size_t>(i)];
    }
    o.has_k0 = true;
  }
  o.learner.epsilon = r.real_or(of, op, "epsilon", 1e-15, 1e3, o.learner.epsilon);
  o.learner.max_iterations = static_cast<int>(
      r.integer_or(of, op, "max_iterations", 1, OutputFeedbackConfig::Learner::kMaxIterations,
                   o.learner.max_iterations));
  o.learner.rank_tolerance =
      r.real_or(of, op, "rank_tolerance", 1e-16, 1e-2, o.learner.rank_tolerance);
}

// control.speed_bin_edges_mps: strictly increasing, covering the cruise and follow speeds.
void read_speed_bins(const Reader& r, const YAML::Node& ctl, ControlConfig& k) {
  const std::string p = "control";
  if (has(ctl, "speed_bin_edges_mps")) {
    k.speed_bin_edges_mps = r.reals(ctl, p, "speed_bin_edges_mps", -1, 0.0, 100.0);
  }
  const auto& edges = k.speed_bin_edges_mps;
  const std::string rule = "allowed: 2.." + std::to_string(kMaxSpeedBins + 1) +
                           " strictly increasing edges >= 0 whose range covers cruise_speed_mps "
                           "and follow_speed_mps";
  if (edges.size() < 2 || edges.size() > kMaxSpeedBins + 1) {
    r.fail_key(ctl, p, "speed_bin_edges_mps",
               "has " + std::to_string(edges.size()) + " edges; " + rule);
  }
  for (std::size_t i = 1; i < edges.size(); ++i) {
    if (!(edges[i] > edges[i - 1])) {
      std::ostringstream s;
      s << "edge " << i << " (" << edges[i] << ") is not above edge " << i - 1 << " ("
        << edges[i - 1] << "); " << rule;
      r.fail_key(ctl, p, "speed_bin_edges_mps", s.str());
    }
  }
  for (const auto& [name, speed] :
       {std::pair<const char*, double>{"cruise_speed_mps", k.cruise_speed_mps},
        {"follow_speed_mps", k.follow_speed_mps}}) {
    if (speed < edges.front() || speed > edges.back()) {
      std::ostringstream s;
      s << "the bins [" << edges.front() << ", " << edges.back() << "] do not cover " << name
        << " = " << speed << "; " << rule;
      r.fail_key(ctl, p, "speed_bin_edges_mps", s.str());
    }
  }
}

// The car's model (eqs. (1)–(2)) at the loop's t_s, validated with the control section.
void check_vehicle(const Reader& r, const YAML::Node& ctl, const YAML::Node& vehicle_node,
                   DaemonConfig& c) {
  const std::string p = "control";
  const ControlConfig& k = c.control;
  // The car's model: t_s is the loop's; the nominal speed defaults to the cruise speed.
  c.vehicle.sample_time_s = k.sample_time_s;
  if (!has(vehicle_node, "speed_mps")) {
    c.vehicle.speed_mps = k.cruise_speed_mps;
  }
  std::vector<Field> vf =
      fields_of(vehicle_node, "vehicle",
                {"mass_kg", "yaw_inertia_kgm2", "cornering_front_n_per_rad",
                 "cornering_rear_n_per_rad", "cg_to_front_m", "cg_to_rear_m", "speed_mps"});
  vf.push_back({"sample_time_s", ctl, p, "sample_time_s"});
  check_message(r, model::validate(c.vehicle), vf, vehicle_node, "vehicle");
}

// exploration: the sum of sinusoids added to u while a bin learns (Algorithm 2, step 1).
void read_exploration(const Reader& r, const YAML::Node& ctl, ControlConfig& k) {
  const YAML::Node& root = r.yaml().root();
  const std::string p = "control";
  const std::string ep = "exploration";
  const YAML::Node ex = r.map(root, "", ep, config_keys::kExploration, true);
  adp::ExplorationConfig& x = k.exploration;
  x.amplitude = r.real(ex, ep, "amplitude_rad", 0.0, 1.0);
  x.omega_min_rad_s = r.any_real_or(ex, ep, "omega_min_rad_s", x.omega_min_rad_s);
  x.omega_max_rad_s = r.any_real_or(ex, ep, "omega_max_rad_s", x.omega_max_rad_s);
  r.value(ex, ep, "omega_min_rad_s");
  r.value(ex, ep, "omega_max_rad_s");
  x.count = static_cast<int>(r.integer(ex, ep, "count", 1, adp::SumOfSinusoids::kMaxSinusoids));
  x.seed = r.yaml().unsigned_integer(ex, ep, "seed");
  std::vector<Field> xf = {{"amplitude", ex, ep, "amplitude_rad"},
                           {"omega_min_rad_s", ex, ep, "omega_min_rad_s"},
                           {"omega_max_rad_s", ex, ep, "omega_max_rad_s"},
                           {"count", ex, ep, "count"},
                           {"sample time", ctl, p, "sample_time_s"}};
  check_message(r, adp::validate(x, k.sample_time_s), xf, ex, ep);
}

// control.trial: the guarded trial of every learned gain (control/gain_trial.hpp).
void read_trial(const Reader& r, const YAML::Node& ctl, DaemonConfig& c) {
  const std::string tp = "control.trial";
  const YAML::Node n =
      r.map(ctl, "control", "trial",
            {"duration_s", "max_offset_m", "max_heading_rad", "cost_factor", "wait_s"}, false);
  control::TrialConfig& t = c.control.trial;
  t.duration_s = r.real_or(n, tp, "duration_s", 0.0, 600.0, t.duration_s);
  const double half_lane = 0.5 * c.lane.width_m;
  t.max_offset_m =
      r.real_or(n, tp, "max_offset_m", 1e-3, 10.0, std::min(t.max_offset_m, half_lane));
  if (!(t.max_offset_m < half_lane) && has(n, "max_offset_m")) {
    r.fail_key(n, tp, "max_offset_m",
               "must be below half the lane width (" + std::to_string(half_lane) +
                   " m): beyond it the car is out of its lane");
  }
  t.max_heading_rad = r.real_or(n, tp, "max_heading_rad", 1e-3, kPi / 2, t.max_heading_rad);
  t.cost_factor = r.real_or(n, tp, "cost_factor", 1.0, 1e6, t.cost_factor);
  t.wait_s = r.real_or(n, tp, "wait_s", 0.0, 600.0, t.wait_s);
}

}  // namespace

void read_control(const Reader& r, DaemonConfig& c, const YAML::Node& vehicle_node) {
  const YAML::Node& root = r.yaml().root();
  const std::string p = "control";
  const YAML::Node ctl = r.map(root, "", p, config_keys::kControl, true);
  ControlConfig& k = c.control;
  k.sample_time_s = r.real(ctl, p, "sample_time_s", 1e-3, 1.0);
  const bool kinematic = has(ctl, "k0") && ctl["k0"].IsScalar();
  if (kinematic) {  // a word: only `kinematic` (else the error names both forms)
    r.choice_or(ctl, p, "k0", {"kinematic"}, "kinematic");
  } else {
    const auto k0 = r.reals(ctl, p, "k0", 4, -1e6, 1e6);
    k.k0 << k0[0], k0[1], k0[2], k0[3];
  }
  const auto q = r.reals(ctl, p, "q_diag", 4, 0.0, 1e9);
  k.q_diag << q[0], q[1], q[2], q[3];
  k.r = r.reals(ctl, p, "r_diag", 1, 1e-9, 1e9)[0];
  k.learning_samples =
      static_cast<int>(r.integer_or(ctl, p, "learning_samples", 1, 1000000, k.learning_samples));
  k.learner.epsilon = r.real_or(ctl, p, "epsilon", 1e-15, 1e3, k.learner.epsilon);
  k.learner.max_iterations = static_cast<int>(
      r.integer_or(ctl, p, "max_iterations", 1, adp::StateFeedbackLearner<4, 1>::kMaxIterations,
                   k.learner.max_iterations));
  k.learner.rank_tolerance =
      r.real_or(ctl, p, "rank_tolerance", 1e-16, 1e-2, k.learner.rank_tolerance);
  k.fallback_to_nearest_learned =
      r.flag_or(ctl, p, "fallback_to_nearest_learned", k.fallback_to_nearest_learned);
  k.learn = r.flag_or(ctl, p, "learn", k.learn);
  k.learn_from = r.choice_or(ctl, p, "learn_from", {"window", "states"}, "window") == "states"
                     ? ControlConfig::LearnFrom::kStates
                     : ControlConfig::LearnFrom::kWindow;
  k.window_timeout_s = r.real_or(ctl, p, "window_timeout_s", 0.1, 600.0, k.window_timeout_s);
  const std::string identify = r.string_or(ctl, p, "identify", false, "c");
  if (const std::string e = ident::parse_fit_parameters(identify, &c.identification.fit);
      !e.empty()) {
    r.fail_key(ctl, p, "identify", "'" + identify + "': " + e);
  }
  c.identification.servo_time_constant_s =
      r.real_or(ctl, p, "servo_time_constant_s", 0.0, 1.0, c.identification.servo_time_constant_s);
  if (const std::string e = ident::validate(c.identification); !e.empty()) {
    r.fail_key(ctl, p, "identify", e);
  }
  read_trial(r, ctl, c);
  const double top = c.pwm.actuation.esc.forward_max_speed_mps;
  k.cruise_speed_mps = r.real_or(ctl, p, "cruise_speed_mps", 0.01, top, k.cruise_speed_mps);
  k.follow_speed_mps = r.real_or(ctl, p, "follow_speed_mps", 0.01, top, k.follow_speed_mps);
  const double limit_rad = c.pwm.actuation.steering.limit_deg * kPi / 180.0;
  k.max_steering_rad = r.real_or(ctl, p, "max_steering_rad", 1e-3, limit_rad,
                                 std::min(k.max_steering_rad, limit_rad));

  k.feedback = r.choice_or(ctl, p, "feedback", {"state", "output"}, "state") == "output"
                   ? ControlConfig::Feedback::kOutput
                   : ControlConfig::Feedback::kState;
  read_output_feedback(r, ctl, k);
  read_speed_bins(r, ctl, k);
  check_vehicle(r, ctl, vehicle_node, c);
  if (kinematic) {  // after the vehicle's checks: l_f + l_r is a valid length by now
    k.k0_source = ControlConfig::K0Source::kKinematic;
    try {
      k.k0 = adp::kinematic_initial_gain(c.vehicle.cg_to_front_m + c.vehicle.cg_to_rear_m,
                                         k.cruise_speed_mps, k.sample_time_s, k.q_diag(0),
                                         k.q_diag(2), k.r);
    } catch (const std::invalid_argument& e) {
      r.fail_key(ctl, p, "k0", e.what());
    }
  }
  read_exploration(r, ctl, k);
}

// safety.plausibility: [min, max] pairs for the map, limits between fixes, the road margin.
namespace {

void read_plausibility(const Reader& r, const YAML::Node& s, DaemonConfig& c) {
  const std::string pp = "safety.plausibility";
  const YAML::Node n =
      r.map(s, "safety", "plausibility",
            {"map_x_m", "map_y_m", "max_speed_mps", "max_jump_m", "off_road_m", "hold_us"}, false);
  safety::PlausibilityConfig& v = c.safety.plausibility;
  constexpr double kMapLimit = 1e5;  // m: Marvelmind maps are tens of metres
  for (const char* key : {"map_x_m", "map_y_m"}) {
    if (!has(n, key)) {
      continue;
    }
    const std::vector<double> b = r.reals(n, pp, key, 2, -kMapLimit, kMapLimit);
    if (!(b[0] < b[1])) {
      r.fail_key(n, pp, key, "must be [min, max] with min < max (m)");
    }
    (std::string(key) == "map_x_m" ? v.map_x_min_m : v.map_y_min_m) = b[0];
    (std::string(key) == "map_x_m" ? v.map_x_max_m : v.map_y_max_m) = b[1];
  }
  v.max_speed_mps = r.real_or(n, pp, "max_speed_mps", 0.01, 20.0, v.max_speed_mps);
  v.max_jump_m = r.real_or(n, pp, "max_jump_m", 0.01, 100.0, v.max_jump_m);
  v.off_road_m = r.real_or(n, pp, "off_road_m", 0.0, 100.0, v.off_road_m);
  v.hold_us = r.integer_or(n, pp, "hold_us", 0, 60'000'000, v.hold_us);
  const std::string invalid = safety::validate(v, "");  // the core's own contract, as a guard
  if (!invalid.empty()) {
    r.fail_key(n.IsDefined() ? n : s, pp, invalid.substr(0, invalid.find(':')),
               invalid.substr(invalid.find(':') + 2));
  }
  // The lanes must lie on the map, or every fix on the road would be a fault.
  const double side = c.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  for (int lane : {0, c.lane.count - 1}) {
    const double y = c.lane.lane0_centre_y_m + side * lane * c.lane.width_m;
    if (y < v.map_y_min_m || y > v.map_y_max_m) {
      r.fail_key(n.IsDefined() ? n : s, pp, "map_y_m",
                 "lane " + std::to_string(lane) + "'s centre y = " + std::to_string(y) +
                     " m is outside the map: widen map_y_m or fix lane.lane0_centre_y_m");
    }
  }
}

}  // namespace

void read_safety(const Reader& r, DaemonConfig& c) {
  const std::string p = "safety";
  const YAML::Node s =
      r.map(r.yaml().root(), "", p,
            {"gap", "manoeuvre", "position_stale_us", "overrun_streak_limit", "i2c_failure_limit",
             "on_fault", "engage_on_start", "command_timeout_us", "plausibility"},
            false);
  SafetyConfig& v = c.safety;
  safety::ManoeuvreConfig& m = v.manoeuvre;
  const std::string gp = "safety.gap";
  const YAML::Node g =
      r.map(s, p, "gap",
            {"headway_s", "standstill_m", "max_age_us", "max_future_us", "forget_after_us"}, false);
  m.gap.headway_s = r.any_real_or(g, gp, "headway_s", m.gap.headway_s);
  m.gap.standstill_m = r.any_real_or(g, gp, "standstill_m", m.gap.standstill_m);
  m.gap.max_age_us = r.any_integer_or(g, gp, "max_age_us", m.gap.max_age_us);
  m.gap.max_future_us = r.any_integer_or(g, gp, "max_future_us", m.gap.max_future_us);
  m.gap.forget_after_us = r.any_integer_or(g, gp, "forget_after_us", m.gap.forget_after_us);
  const std::string mp = "safety.manoeuvre";
  const YAML::Node mn = r.map(s, p, "manoeuvre",
                              {"start_margin_m", "converged_x1_m", "converged_x3_rad", "dwell_s",
                               "request_wait_s", "follow_after_abort"},
                              false);
  m.start_margin_m = r.any_real_or(mn, mp, "start_margin_m", m.start_margin_m);
  m.converged_x1_m = r.any_real_or(mn, mp, "converged_x1_m", m.converged_x1_m);
  m.converged_x3_rad = r.any_real_or(mn, mp, "converged_x3_rad", m.converged_x3_rad);
  m.dwell_s = r.any_real_or(mn, mp, "dwell_s", m.dwell_s);
  m.request_wait_s = r.any_real_or(mn, mp, "request_wait_s", m.request_wait_s);
  m.follow_after_abort = r.flag_or(mn, mp, "follow_after_abort", m.follow_after_abort);
  m.lane_count = c.lane.count;  // one source: lane.count
  std::vector<Field> f = fields_of(
      g, gp, {"headway_s", "standstill_m", "max_age_us", "max_future_us", "forget_after_us"});
  for (Field& x : fields_of(
           mn, mp,
           {"start_margin_m", "converged_x1_m", "converged_x3_rad", "dwell_s", "request_wait_s"})) {
    f.push_back(x);
  }
  check_message(r, safety::validate(m, ""), f, s.IsDefined() ? s : r.yaml().root(), p);
  if (m.converged_x1_m >= 0.5 * c.lane.width_m) {
    r.fail_key(mn.IsDefined() ? mn : s, mp, "converged_x1_m",
               "must be below half the lane width (" + std::to_string(0.5 * c.lane.width_m) +
                   " m); allowed (0, lane.width_m / 2)");
  }

  v.position_stale_us =
      r.integer_or(s, p, "position_stale_us", 1000, 10'000'000, v.position_stale_us);
  v.overrun_streak_limit =
      static_cast<int>(r.integer_or(s, p, "overrun_streak_limit", 1, 1000, v.overrun_streak_limit));
  v.i2c_failure_limit =
      static_cast<int>(r.integer_or(s, p, "i2c_failure_limit", 1, 1000, v.i2c_failure_limit));
  v.on_fault = r.choice_or(s, p, "on_fault", {"hold", "exit"}, "hold") == "exit"
                   ? SafetyConfig::OnFault::kExit
                   : SafetyConfig::OnFault::kHold;
  v.engage_on_start = r.flag_or(s, p, "engage_on_start", v.engage_on_start);
  v.command_timeout_us =
      r.integer_or(s, p, "command_timeout_us", 0, 60'000'000, v.command_timeout_us);
  read_plausibility(r, s, c);
}

void read_estimator(const Reader& r, DaemonConfig& c) {
  const std::string p = "estimator";
  const std::initializer_list<const char*> keys = {
      "position_std_m",         "yaw_rate_std_radps",
      "heading_std_rad",        "accel_noise_mps2",
      "yaw_accel_noise_radps2", "position_walk_std_m",
      "initial_heading_rad",    "initial_heading_std_rad",
      "initial_speed_std_mps",  "initial_yaw_rate_std_radps",
      "position_gate_chi2",     "max_consecutive_gated",
      "max_sample_lag_us",      "fix_stale_limit_us",
      "max_predict_step_s",     "gyro_z_sign"};
  const YAML::Node e = r.map(r.yaml().root(), "", p, keys, false);
  estimation::PoseFilterConfig& f = c.estimator;
  f.position_std_m = r.any_real_or(e, p, "position_std_m", f.position_std_m);
  f.yaw_rate_std_radps = r.any_real_or(e, p, "yaw_rate_std_radps", f.yaw_rate_std_radps);
  f.heading_std_rad = r.any_real_or(e, p, "heading_std_rad", f.heading_std_rad);
  f.accel_noise_mps2 = r.any_real_or(e, p, "accel_noise_mps2", f.accel_noise_mps2);
  f.yaw_accel_noise_radps2 =
      r.any_real_or(e, p, "yaw_accel_noise_radps2", f.yaw_accel_noise_radps2);
  f.position_walk_std_m = r.any_real_or(e, p, "position_walk_std_m", f.position_walk_std_m);
  f.initial_heading_rad = r.any_real_or(e, p, "initial_heading_rad", f.initial_heading_rad);
  f.initial_heading_std_rad =
      r.any_real_or(e, p, "initial_heading_std_rad", f.initial_heading_std_rad);
  f.initial_speed_std_mps = r.any_real_or(e, p, "initial_speed_std_mps", f.initial_speed_std_mps);
  f.initial_yaw_rate_std_radps =
      r.any_real_or(e, p, "initial_yaw_rate_std_radps", f.initial_yaw_rate_std_radps);
  f.position_gate_chi2 = r.any_real_or(e, p, "position_gate_chi2", f.position_gate_chi2);
  f.max_consecutive_gated = static_cast<int>(
      r.integer_or(e, p, "max_consecutive_gated", -1000000, 1000000, f.max_consecutive_gated));
  f.max_sample_lag_us = r.any_integer_or(e, p, "max_sample_lag_us", f.max_sample_lag_us);
  f.fix_stale_limit_us = r.any_integer_or(e, p, "fix_stale_limit_us", f.fix_stale_limit_us);
  f.max_predict_step_s = r.any_real_or(e, p, "max_predict_step_s", f.max_predict_step_s);
  f.gyro_z_sign = r.any_real_or(e, p, "gyro_z_sign", f.gyro_z_sign);
  f.lateral_convention = c.lane.convention;  // one source: lane.convention
  check_message(r, estimation::validate(f), fields_of(e, p, keys),
                e.IsDefined() ? e : r.yaml().root(), p);
}

void read_depth(const Reader& r, DaemonConfig& c) {
  const YamlReader& y = r.yaml();
  const std::string p = "depth";
  const YAML::Node n = r.map(
      y.root(), "", p,
      {"enabled", "obstacle_centre_m", "clear_left_m", "emergency_centre_m", "max_age_us"}, false);
  DepthConfig& dc = c.depth;
  dc.enabled = r.flag_or(n, p, "enabled", dc.enabled);
  dc.obstacle_centre_m = r.real_or(n, p, "obstacle_centre_m", 0.01, 100.0, dc.obstacle_centre_m);
  dc.clear_left_m = r.real_or(n, p, "clear_left_m", 0.01, 100.0, dc.clear_left_m);
  dc.emergency_centre_m = r.real_or(n, p, "emergency_centre_m", 0.01, 100.0, dc.emergency_centre_m);
  dc.max_age_us = r.integer_or(n, p, "max_age_us", 1000, 10'000'000, dc.max_age_us);
}

void read_platoon(const Reader& r, DaemonConfig& c) {
  const YamlReader& y = r.yaml();
  const std::string p = "platoon";
  const YAML::Node n = r.map(y.root(), "", p, config_keys::kPlatoon, false);
  follow::PlatoonConfig& pc = c.platoon;
  pc.enabled = r.flag_or(n, p, "enabled", pc.enabled);
  pc.leader_id =
      static_cast<std::int32_t>(r.integer_or(n, p, "leader_id", 0, 2147483647, pc.leader_id));
  pc.leader_max_age_us =
      r.integer_or(n, p, "leader_max_age_us", 1000, 2'000'000, pc.leader_max_age_us);
  for (const auto& [key, field] :
       {std::pair<const char*, double*>{"standstill_m", &pc.standstill_m},
        {"headway_s", &pc.headway_s},
        {"gain_per_s", &pc.gain_per_s},
        {"max_speed_mps", &pc.max_speed_mps},
        {"max_accel_mps2", &pc.max_accel_mps2},
        {"max_decel_mps2", &pc.max_decel_mps2},
        {"max_steering_rad", &pc.max_steering_rad},
        {"min_distance_m", &pc.min_distance_m}}) {
    *field = r.any_real_or(n, p, key, *field);
  }
  // The ranges are PlatoonFollower's (runtime/platoon.hpp); its message names the field.
  check_message(r, validate(pc), fields_of(n, p, config_keys::kPlatoon), n, p);
  if (pc.enabled && !(pc.leader_id >= 0)) {
    r.fail_key(n, p, "leader_id", "must be >= 0");
  }
}

}  // namespace adpilot::runtime::config
