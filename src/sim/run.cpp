// One hardware-in-the-loop simulation run of the daemon (see sim_run.hpp).
#include "adpilot/sim/run.hpp"

#include <lcm/lcm-cpp.hpp>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::sim {

namespace {

using Gain = Eigen::Matrix<double, 1, 4>;

model::LateralModel car_model(const runtime::DaemonConfig& config, double speed_mps) {
  model::LateralParams p = config.vehicle;
  p.speed_mps = speed_mps;
  p.sample_time_s = config.control.sample_time_s;
  const model::Discretisation d =
      config.sim ? config.sim->plant : model::Discretisation::kZeroOrderHold;
  return model::discrete_lateral_model(p, d);
}

// The state cost: Q, or CᵀQ_yC = diag(q1, 0, q3, 0) with output feedback (cost on y only).
Eigen::Matrix4d q_matrix(const runtime::DaemonConfig& config) {
  const bool output = config.control.feedback == runtime::ControlConfig::Feedback::kOutput;
  Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 4; ++i) {
    q(i, i) = output && (i == 1 || i == 3) ? 0.0 : config.control.q_diag(i);
  }
  return q;
}

std::string gain_text(const control::ScheduleGain& k) {
  std::ostringstream os;
  os << std::setprecision(6) << "[";
  for (int i = 0; i < k.cols(); ++i) {
    os << (i > 0 ? ", " : "") << k(0, i);
  }
  os << "]";
  return os.str();
}

}  // namespace

Gain model_optimal_gain(const runtime::DaemonConfig& config, double speed_mps) {
  const model::LateralModel m = car_model(config, speed_mps);
  Eigen::MatrixXd r(1, 1);
  r(0, 0) = config.control.r;
  math::PolicyIterationOptions o;
  o.epsilon = 1e-12;
  o.max_iterations = 200;
  const math::PolicyIterationResult pi =
      math::policy_iteration(m.a, m.b, q_matrix(config), r, config.control.k0, o);
  return Gain(pi.k);
}

double model_cost_from_lane_offset(const runtime::DaemonConfig& config, double speed_mps,
                                   const Gain& k) {
  const model::LateralModel m = car_model(config, speed_mps);
  const Eigen::Matrix4d acl = m.a - m.b * k;
  if (math::spectral_radius(acl) >= 1.0) {
    return std::numeric_limits<double>::infinity();
  }
  const Eigen::Matrix4d weight = q_matrix(config) + k.transpose() * config.control.r * k;
  const Eigen::MatrixXd p = math::solve_discrete_lyapunov(acl, weight);
  Eigen::Vector4d x0 = Eigen::Vector4d::Zero();
  x0(0) = config.lane.width_m;
  return x0.dot(p * x0);
}

Eigen::Matrix<double, 1, 6> model_optimal_output_gain(const runtime::DaemonConfig& config,
                                                      double speed_mps) {
  runtime::DaemonConfig c = config;
  c.control.feedback = runtime::ControlConfig::Feedback::kOutput;  // Q = CᵀQ_yC
  return model_optimal_gain(c, speed_mps) * output_feedback_theta(config, speed_mps);
}

double model_output_cost_from_lane_offset(const runtime::DaemonConfig& config, double speed_mps,
                                          const Eigen::Matrix<double, 1, 6>& k) {
  const Eigen::MatrixXd theta = output_feedback_theta(config, speed_mps);
  const Eigen::MatrixXd f = control::output_feedback_closed_loop(theta, k);
  if (math::spectral_radius(f) >= 1.0) {
    return std::numeric_limits<double>::infinity();
  }
  runtime::DaemonConfig c = config;
  c.control.feedback = runtime::ControlConfig::Feedback::kOutput;
  const Eigen::MatrixXd weight =
      theta.transpose() * q_matrix(c) * theta + k.transpose() * config.control.r * k;
  const Eigen::MatrixXd p = math::solve_discrete_lyapunov(f, weight);
  Eigen::Matrix<double, 6, 1> z0 = Eigen::Matrix<double, 6, 1>::Zero();
  z0(2) = config.lane.width_m;  // y_{k−1} = y_{k−2} = (w, 0), no steering
  z0(4) = config.lane.width_m;
  return z0.dot(p * z0);
}

namespace {

// The trajectory CSV of SimRunOptions::csv_path, its header written.
std::unique_ptr<std::ofstream> open_trajectory_csv(const std::string& path,
                                                   const runtime::DaemonConfig& config) {
  auto csv = std::make_unique<std::ofstream>(path);
  if (!*csv) {
    throw std::runtime_error(path + ": cannot write the trajectory CSV");
  }
  *csv << "t_s,tick,phase,engaged,target_lane,X_m,Y_m,psi_rad,v_mps,x1,x2,x3,x4,"
          "x1_true,x2_true,x3_true,x4_true,u_rad,steering_rad,speed_bin,k_learned,ego_s_m,"
          "platooning,leader_distance_m,spacing_m,speed_command_mps";
  for (const runtime::ScriptedNeighbour& n : config.sim->neighbours) {
    *csv << ",n" << n.vehicle_id << "_lane,n" << n.vehicle_id << "_s_m";
  }
  *csv << "\n";
  *csv << std::setprecision(9);
  return csv;
}

// The daemon's tick observer of a simulation run: the manoeuvre's cost J over the change on the
// true state, the platoon's distances, the learning speeds, the trajectory CSV.
class RunRecorder {
 public:
  RunRecorder(const runtime::DaemonConfig& config, const SimBridge& bridge, SimRunResult& result,
              std::ofstream* csv, int bins)
      : config_(config),
        bridge_(bridge),
        result_(result),
        csv_(csv),
        q_(q_matrix(config)),
        learn_speed_(static_cast<std::size_t>(bins), std::numeric_limits<double>::quiet_NaN()) {}

  void on_tick(const runtime::Daemon& d) {
    const control::ControllerOutput& o = d.controller().output();
    if (o.learning_event && o.learned_bin >= 0) {
      learn_speed_[static_cast<std::size_t>(o.learned_bin)] = bridge_.true_speed_mps();
    }
    Eigen::Vector4d truth = Eigen::Vector4d::Zero();
    bridge_.true_lateral_state(o.lane_centre_y_m, &truth);
    record_manoeuvre(o, truth);
    const double leader_distance_m =
        o.platooning ? record_platoon(o, truth) : std::numeric_limits<double>::quiet_NaN();
    if (csv_ != nullptr) {
      write_row(d, o, truth, leader_distance_m);
    }
  }

  // The speed the simulated car had when bin `b` learned (NaN: it did not).
  double learn_speed(int b) const { return learn_speed_[static_cast<std::size_t>(b)]; }

 private:
  void record_manoeuvre(const control::ControllerOutput& o, const Eigen::Vector4d& truth) {
    if (o.engaged && o.manoeuvre.phase == safety::Phase::kKeepLane) {
      ++result_.keep_lane_ticks;
      sum_x1_sq_ += truth(0) * truth(0);
      result_.keep_lane_rms_x1_m =
          std::sqrt(sum_x1_sq_ / static_cast<double>(result_.keep_lane_ticks));
    }
    if (!o.pose.fix_stale) {
      const double age_ms = static_cast<double>(o.pose.fix_age_us) * 1e-3;
      ++aged_ticks_;
      result_.fix_age_mean_ms += (age_ms - result_.fix_age_mean_ms) / aged_ticks_;
      result_.fix_age_max_ms = std::max(result_.fix_age_max_ms, age_ms);
    }
    if (o.manoeuvre.phase == safety::Phase::kChangeLane) {
      ++result_.change_ticks;
      result_.j_change +=
          truth.dot(q_ * truth) + config_.control.r * o.u_request_rad * o.u_request_rad;
    }
    if (o.manoeuvre.phase == safety::Phase::kAbort) {
      result_.aborted = true;
    }
    result_.emergency_stopped = result_.emergency_stopped || o.emergency_stop;
    result_.depth_requests += o.depth_request ? 1 : 0;
    if (o.manoeuvre.phase == safety::Phase::kFollowLane) {
      result_.change_completed = true;
    }
  }

  // Returns the true distance to the leader.
  double record_platoon(const control::ControllerOutput& o, const Eigen::Vector4d& truth) {
    double leader_distance_m = std::numeric_limits<double>::quiet_NaN();
    for (const NeighbourState& n : bridge_.neighbours()) {
      if (n.vehicle_id == config_.platoon.leader_id) {  // front bumpers: same as centres
        leader_distance_m = n.position_m - bridge_.ego_position_m();
      }
    }
    result_.platoon_min_distance_m =
        result_.platoon_ticks == 0 ? leader_distance_m
                                   : std::min(result_.platoon_min_distance_m, leader_distance_m);
    ++result_.platoon_ticks;
    result_.platoon_fault_ticks += o.platoon.ok ? 0 : 1;
    result_.platoon_final_distance_m = leader_distance_m;
    result_.platoon_final_spacing_m = o.platoon.spacing_m;
    result_.platoon_final_lateral_m = truth(0);
    result_.platoon_final_speed_mps = bridge_.true_speed_mps();
    return leader_distance_m;
  }

  void write_row(const runtime::Daemon& d, const control::ControllerOutput& o,
                 const Eigen::Vector4d& truth, double leader_distance_m) {
    std::ofstream& csv = *csv_;
    const sim::VehicleState& v = bridge_.vehicle_state();
    csv << bridge_.sim_time_s() << ',' << d.counters().ticks << ','
        << static_cast<int>(o.manoeuvre.phase) << ',' << (o.engaged ? 1 : 0) << ','
        << o.manoeuvre.target_lane << ',' << v.x_m << ',' << v.y_m << ',' << v.heading_rad << ','
        << v.speed_mps;
    for (int i = 0; i < 4; ++i) {
      csv << ',' << o.x(i);
    }
    for (int i = 0; i < 4; ++i) {
      csv << ',' << truth(i);
    }
    csv << ',' << o.u_request_rad << ',' << bridge_.steering_rad() << ',' << o.speed_bin << ','
        << (o.k_learned ? 1 : 0) << ',' << bridge_.ego_position_m() << ',' << (o.platooning ? 1 : 0)
        << ',' << leader_distance_m << ',' << (o.platooning ? o.platoon.spacing_m : 0.0) << ','
        << o.command.speed_mps;
    for (const NeighbourState& n : bridge_.neighbours()) {
      csv << ',' << n.lane << ',' << n.position_m;
    }
    csv << '\n';
  }

  const runtime::DaemonConfig& config_;
  const SimBridge& bridge_;
  SimRunResult& result_;
  std::ofstream* csv_;
  Eigen::Matrix4d q_;
  std::vector<double> learn_speed_;
  double sum_x1_sq_ = 0.0;
  double aged_ticks_ = 0.0;
};

// Bin b's gain beside the model-based optimum at the speed it learned at (or the bin's centre).
SimBinReport bin_report(const runtime::DaemonConfig& config, const control::Controller& c, int b,
                        double learn_speed_mps) {
  const std::vector<double>& edges = config.control.speed_bin_edges_mps;
  SimBinReport r;
  r.bin = b;
  const control::BinStatus& st = c.bin_status(b);
  r.learned = c.gains().is_learned(static_cast<std::size_t>(b));
  r.attempts = st.attempts;
  r.outcome = st.has_result ? st.message : "no data";
  const double centre =
      0.5 * (edges[static_cast<std::size_t>(b)] + edges[static_cast<std::size_t>(b) + 1]);
  r.speed_mps = std::isfinite(learn_speed_mps) ? learn_speed_mps : centre;
  bool own = false;
  r.k = c.gain_for_bin(b, &own);
  if (!(r.speed_mps > 0.0)) {
    return r;
  }
  try {
    if (c.output_feedback()) {
      const Eigen::Matrix<double, 1, 6> k = r.k, k0 = output_feedback_k0(config, b);
      const Eigen::Matrix<double, 1, 6> ks = model_optimal_output_gain(config, r.speed_mps);
      r.k0 = k0;
      r.k_star = ks;
      r.j_k0 = model_output_cost_from_lane_offset(config, r.speed_mps, k0);
      r.j_k = model_output_cost_from_lane_offset(config, r.speed_mps, k);
      r.j_star = model_output_cost_from_lane_offset(config, r.speed_mps, ks);
    } else {
      const Gain k = r.k;
      r.k0 = config.control.k0;
      r.k_star = model_optimal_gain(config, r.speed_mps);
      r.j_k0 = model_cost_from_lane_offset(config, r.speed_mps, config.control.k0);
      r.j_k = model_cost_from_lane_offset(config, r.speed_mps, k);
      r.j_star = model_cost_from_lane_offset(config, r.speed_mps, r.k_star);
    }
    r.relative_error = (r.k - r.k_star).norm() / r.k_star.norm();
  } catch (const std::exception& e) {
    r.outcome += std::string("; no model comparison: ") + e.what();
  }
  return r;
}

}  // namespace

SimRunResult run_simulation(const runtime::DaemonConfig& config_in, const SimRunOptions& options) {
  if (!config_in.sim) {
    throw std::invalid_argument(config_in.source_path +
                                ": no `sim:` section: this configuration is for the car");
  }
  runtime::DaemonConfig config = config_in;
  if (!options.lcm_url.empty()) {
    config.telemetry.url = options.lcm_url;
  }
  SimRunResult result;
  result.start_lane = config.lane.start_lane;
  result.tick_sync_fix = config.runtime.tick_sync == runtime::RuntimeConfig::TickSync::kFix;
  result.learning_source =
      config.sim->learning_state == runtime::SimConfig::LearningState::kTruth
          ? "the simulated car's true lateral state (sim.learning_state: truth)"
          : "the estimator's lateral state, as on the car "
            "(sim.learning_state: estimate)";

  lcm::LCM lcm(config.telemetry.url);
  if (!lcm.good()) {
    throw std::runtime_error("LCM could not start on " + config.telemetry.url +
                             " (for udpm:// a multicast route is needed, see README)");
  }
  telemetry::Telemetry telemetry(config.telemetry, lcm);
  std::string error;
  if (!telemetry.start(&error)) {
    throw std::runtime_error("telemetry: " + error);
  }
  SimBridgeOptions bridge_options;
  bridge_options.realtime_factor = options.realtime_factor;
  SimBridge bridge(config, &lcm, inbound_handled(telemetry), bridge_options);
  runtime::Daemon daemon(config, bridge, &telemetry, nullptr);
  const std::unique_ptr<std::ofstream> csv =
      options.csv_path.empty() ? nullptr : open_trajectory_csv(options.csv_path, config);
  RunRecorder recorder(config, bridge, result, csv.get(), daemon.controller().bin_count());
  daemon.set_tick_observer([&](const runtime::Daemon& d) {
    recorder.on_tick(d);
    if (options.on_tick) {
      options.on_tick(d, bridge);
    }
  });
  if (options.on_tick_begin) {
    daemon.set_tick_begin_observer(
        [&options, &bridge](const runtime::Daemon& d) { options.on_tick_begin(d, bridge); });
  }
  runtime::DaemonOptions daemon_options;
  daemon_options.max_ticks = options.max_ticks;
  daemon_options.stop = options.stop;
  daemon_options.finished = &bridge.finished();
  daemon_options.state_reference = &bridge;
  daemon_options.wait_for_learning = true;  // the simulated clock waits for the helper
  daemon_options.log = [&result, &options](const std::string& line) {
    result.log.push_back(line);
    if (options.log) {
      options.log(line);
    }
  };
  result.daemon = daemon.run(daemon_options);
  telemetry.stop();

  const control::Controller& c = daemon.controller();
  result.final_target_lane = c.output().manoeuvre.target_lane;
  result.final_lane = c.output().current_lane;
  result.sim_time_s = bridge.sim_time_s();
  result.sim = bridge.counters();
  result.counters = daemon.counters();
  result.health = daemon.last_health();
  result.final_steering_pulse_us = bridge.pca().pulse_us(config.devices.steering_channel);
  result.final_throttle_pulse_us = bridge.pca().pulse_us(config.devices.throttle_channel);
  for (int b = 0; b < c.bin_count(); ++b) {
    result.bins.push_back(bin_report(config, c, b, recorder.learn_speed(b)));
  }
  return result;
}

std::string format_summary(const SimRunResult& r) {
  std::ostringstream os;
  os << std::setprecision(4);
  os << "simulated " << r.sim_time_s << " s, " << r.daemon.ticks << " ticks: " << r.daemon.reason
     << " (exit code " << r.daemon.exit_code << ")\n";
  os << "learning from: " << r.learning_source << "\n";
  const bool output = !r.bins.empty() && r.bins.front().k.cols() == 6;
  os << (output ? "gain schedule, OUTPUT FEEDBACK (learned K~ on z = [u_k-1, u_k-2, y_k-1, "
                  "y_k-2] beside K~* = K* Theta of the simulated car):\n"
                : "gain schedule (learned K beside the simulated car's model-based optimum "
                  "K*):\n");
  for (const SimBinReport& b : r.bins) {
    os << "  bin " << b.bin << " at " << b.speed_mps
       << " m/s: " << (b.learned ? "learned " : "not learned ") << gain_text(b.k) << "\n"
       << "      K* " << gain_text(b.k_star) << ", |K - K*|/|K*| = " << b.relative_error
       << "; J(K0) = " << b.j_k0 << ", J(K) = " << b.j_k << ", J(K*) = " << b.j_star << "  ["
       << b.outcome << ", " << b.attempts << " attempts]\n";
  }
  os << "lane change: " << (r.change_completed ? "completed" : "not completed")
     << (r.aborted ? ", aborted at least once" : "") << "; " << r.change_ticks
     << " ticks changing, measured J over the change " << r.j_change << "\n";
  os << "lane keeping: RMS x1 " << r.keep_lane_rms_x1_m << " m (true) over " << r.keep_lane_ticks
     << " engaged keep-lane ticks; newest fix at the tick " << r.fix_age_mean_ms << " ms old on "
     << "average, at most " << r.fix_age_max_ms
     << " ms (runtime.tick_sync: " << (r.tick_sync_fix ? "fix" : "grid") << ")\n";
  if (r.platoon_ticks > 0) {
    os << "platoon: " << r.platoon_ticks << " ticks following the leader (" << r.platoon_fault_ticks
       << " with a fault), distance min " << r.platoon_min_distance_m << " m, final "
       << r.platoon_final_distance_m << " m vs spacing d = " << r.platoon_final_spacing_m
       << " m, lateral offset " << r.platoon_final_lateral_m << " m, speed "
       << r.platoon_final_speed_mps << " m/s\n";
  }
  if (r.depth_requests > 0 || r.emergency_stopped) {
    os << "depth camera: " << r.depth_requests << " change request(s)"
       << (r.emergency_stopped ? ", EMERGENCY STOP (outputs neutral)" : "") << "\n";
  }
  os << "lanes: start " << r.start_lane << ", final target " << r.final_target_lane
     << ", final (estimated) " << r.final_lane << "\n";
  os << "outputs at exit: steering " << r.final_steering_pulse_us << " us, throttle "
     << r.final_throttle_pulse_us << " us\n";
  os << "serial: " << r.counters.serial_bytes << " bytes, " << r.counters.fixes << " fixes, "
     << r.counters.imu_samples << " IMU samples; neighbours: " << r.counters.neighbour_messages
     << " messages\n";
  os << "decision log:\n";
  for (const std::string& line : r.log) {
    os << "  " << line << "\n";
  }
  return os.str();
}

}  // namespace adpilot::sim
