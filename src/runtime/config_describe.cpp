// describe(): the configuration as adpilotd --check-config prints it.
#include <iomanip>
#include <limits>
#include <sstream>

#include "adpilot/adp/initial_gain.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/runtime/daemon_config.hpp"

using adpilot::math::kPi;

namespace adpilot::runtime {

namespace {
const char* request_word(safety::Request q) {
  switch (q) {
    case safety::Request::kChangeLeft:
      return "left";
    case safety::Request::kChangeRight:
      return "right";
    case safety::Request::kCancel:
      return "cancel";
    case safety::Request::kNone:
      break;
  }
  return "none";
}

void describe_requests(std::ostringstream& o, const std::vector<ScheduledRequest>& list) {
  for (const ScheduledRequest& s : list) {
    o << "    " << request_word(s.request) << " at " << s.time_s << " s after "
      << (s.after_learning ? "the first learned gain" : "the start") << "\n";
  }
}

// devices: the serial port, the PCA9685, the joystick.
void describe_devices(std::ostringstream& o, const DaemonConfig& c) {
  const auto& d = c.devices;
  o << "devices:\n"
    << "  Marvelmind " << d.serial_device << " @ " << d.serial_baud << " Bd, hedgehog "
    << (d.hedgehog_address == 0 ? std::string("any") : std::to_string(d.hedgehog_address)) << "\n"
    << "  PCA9685 " << d.i2c_device << " address 0x" << std::hex << std::setw(2)
    << std::setfill('0') << static_cast<int>(d.pca9685_address) << std::dec << std::setfill(' ')
    << ", steering channel " << d.steering_channel << ", throttle channel " << d.throttle_channel
    << ", " << c.pwm.chip.frequency_hz << " Hz\n"
    << "  joystick " << (d.joystick_device.empty() ? std::string("none") : d.joystick_device)
    << "\n";
}

// The loop, the lanes, the control law and its exploration.
void describe_control(std::ostringstream& o, const DaemonConfig& c) {
  const auto& k = c.control;
  o << "loop: t_s = " << k.sample_time_s << " s (" << 1.0 / k.sample_time_s << " Hz), health "
    << c.runtime.health_rate_hz << " Hz, realtime "
    << (c.runtime.realtime.policy == RealtimePolicy::kEnforce ? "enforce" : "warn")
    << ", SCHED_FIFO " << c.runtime.realtime.fifo_priority << ", mlockall "
    << (c.runtime.realtime.lock_memory ? "on" : "off") << "\n";
  if (c.runtime.tick_sync == RuntimeConfig::TickSync::kFix) {
    o << "  ticks: fix-synchronous (each just after a position fix, waiting at most "
      << c.runtime.tick_margin_s * 1e3 << " ms past its expected arrival; 1/t_s on average)\n";
  } else {
    o << "  ticks: on the grid, every t_s\n";
  }
  o << "lane: " << c.lane.count << " lanes of " << c.lane.width_m << " m, start lane "
    << c.lane.start_lane << ", convention "
    << (c.lane.convention == estimation::LateralConvention::kModelYLeft ? "model_y_left"
                                                                        : "report_eq3")
    << "\n";
  o << "control: cruise " << k.cruise_speed_mps << " m/s, follow " << k.follow_speed_mps
    << " m/s, |u| <= " << k.max_steering_rad << " rad, learning "
    << (k.learn ? "on (" + std::to_string(k.learning_samples) + " samples per bin)"
                : std::string("off"))
    << "\n";
  o << "  K0 = [" << k.k0(0) << ", " << k.k0(1) << ", " << k.k0(2) << ", " << k.k0(3) << "]";
  if (k.k0_source == ControlConfig::K0Source::kKinematic) {
    o << " (kinematic: LQR of the kinematic bicycle model at " << k.cruise_speed_mps << " m/s)";
  }
  o << ", Q = diag(" << k.q_diag(0) << ", " << k.q_diag(1) << ", " << k.q_diag(2) << ", "
    << k.q_diag(3) << "), R = " << k.r << "\n";
  o << "  exploration: amplitude " << k.exploration.amplitude << " rad, " << k.exploration.count
    << " sinusoids in [" << k.exploration.omega_min_rad_s << ", " << k.exploration.omega_max_rad_s
    << "] rad/s (Nyquist " << kPi / k.sample_time_s << " rad/s)\n";
}

// Each speed bin's closed loop with K0 on the nominal model.
void describe_bins(std::ostringstream& o, const DaemonConfig& c) {
  const auto& k = c.control;
  o << "  speed bins (closed-loop spectral radius of K0 on the nominal ZOH model at the bin "
       "centre; < 1 is stable):\n";
  for (std::size_t i = 0; i + 1 < k.speed_bin_edges_mps.size(); ++i) {
    const double lo = k.speed_bin_edges_mps[i], hi = k.speed_bin_edges_mps[i + 1];
    model::LateralParams p = c.vehicle;
    p.speed_mps = std::max(0.5 * (lo + hi), 0.01);  // the model divides by the speed
    const model::LateralModel m = model::zoh_lateral_model(p);
    const Eigen::Matrix4d closed = m.a - m.b * k.k0;
    const double rho = math::spectral_radius(closed);
    // The other choice of K0 beside it: the kinematic one, or the report's Table 2 gain.
    const bool kinematic = k.k0_source == ControlConfig::K0Source::kKinematic;
    double rho_other = std::numeric_limits<double>::quiet_NaN();  // no kinematic K0 for q1 = 0
    if (kinematic || k.q_diag(0) > 0.0) {
      const Eigen::RowVector4d other =
          kinematic ? adp::report_table2_k0()
                    : adp::kinematic_initial_gain(c.vehicle.cg_to_front_m + c.vehicle.cg_to_rear_m,
                                                  k.cruise_speed_mps, k.sample_time_s, k.q_diag(0),
                                                  k.q_diag(2), k.r);
      rho_other = math::spectral_radius(Eigen::Matrix4d(m.a - m.b * other));
    }
    o << "    bin " << i << " [" << lo << ", " << hi << ") m/s at " << p.speed_mps
      << " m/s: rho(A - B K0) = " << std::setprecision(10) << rho << std::setprecision(6)
      << (rho < 1.0 ? " (stable)" : " (NOT stable)") << "; "
      << (kinematic ? "the report's Table 2 K0" : "k0: kinematic") << " would give "
      << std::setprecision(10) << rho_other << std::setprecision(6) << "\n";
  }
}

// The feedback mode; with output feedback each bin's K~0 and its z closed loop (eq. (25)).
void describe_feedback(std::ostringstream& o, const DaemonConfig& c) {
  const auto& k = c.control;
  if (k.feedback == ControlConfig::Feedback::kOutput) {
    o << "  feedback: OUTPUT (Algorithm 4): y = (x1, x3), z = [u_k-1, u_k-2, y_k-1, y_k-2], "
         "Q_y = diag("
      << k.q_diag(0) << ", " << k.q_diag(2) << "); gains in " << c.storage.output_gains_path
      << "\n";
    for (std::size_t i = 0; i + 1 < k.speed_bin_edges_mps.size(); ++i) {
      const int bin = static_cast<int>(i);
      const double v = bin_design_speed(c, bin);
      const Eigen::Matrix<double, 1, 6> k0 = output_feedback_k0(c, bin);
      const double rho = math::spectral_radius(
          control::output_feedback_closed_loop(output_feedback_theta(c, v), k0));
      o << "    bin " << i << " at " << v << " m/s: K~0 = [";
      for (int j = 0; j < 6; ++j) {
        o << (j > 0 ? ", " : "") << k0(0, j);
      }
      o << "]" << (k.output_feedback.has_k0 ? "" : " (K0 Theta)")
        << ", rho of the z closed loop = " << std::setprecision(10) << rho << std::setprecision(6)
        << (rho < 1.0 ? " (stable)" : " (NOT stable)") << "\n";
    }
  } else {
    o << "  feedback: state (Algorithm 2); gains in " << c.storage.gains_path << "\n";
  }
  if (!c.schedule.empty()) {
    o << "  schedule:\n";
    describe_requests(o, c.schedule);
  }
}

// The gap rule of inequalities (4), the faults, the plausibility limits.
void describe_safety(std::ostringstream& o, const DaemonConfig& c) {
  const auto& m = c.safety.manoeuvre;
  o << "safety: S = L + h v with L = " << m.gap.standstill_m << " m, h = " << m.gap.headway_s
    << " s; neighbour data stale after " << m.gap.max_age_us << " us; start margin "
    << m.start_margin_m << " m; converged |x1| <= " << m.converged_x1_m
    << " m, |x3| <= " << m.converged_x3_rad << " rad for " << m.dwell_s << " s\n"
    << "  position stale after " << c.safety.position_stale_us << " us, overrun streak "
    << c.safety.overrun_streak_limit << ", I2C failures " << c.safety.i2c_failure_limit
    << ", on fault " << (c.safety.on_fault == SafetyConfig::OnFault::kExit ? "exit" : "hold")
    << ", engage on start " << (c.safety.engage_on_start ? "yes" : "no") << ", command timeout "
    << (c.safety.command_timeout_us == 0 ? std::string("none")
                                         : std::to_string(c.safety.command_timeout_us) + " us")
    << "\n";
  const safety::PlausibilityConfig& pc = c.safety.plausibility;
  o << "  plausible fixes: x in [" << pc.map_x_min_m << ", " << pc.map_x_max_m << "] m, y in ["
    << pc.map_y_min_m << ", " << pc.map_y_max_m << "] m, within " << pc.max_jump_m << " m + "
    << pc.max_speed_mps << " m/s x dt of the previous fix; off road beyond " << pc.off_road_m
    << " m outside the outer lane edges; fault held " << pc.hold_us << " us\n";
}

// The platoon mode, the telemetry channels, the storage paths.
void describe_io(std::ostringstream& o, const DaemonConfig& c) {
  const follow::PlatoonConfig& pl = c.platoon;
  if (pl.enabled) {
    o << "platoon: after a completed change follow leader " << pl.leader_id
      << " (leader_t): d = " << pl.standstill_m << " m + v * " << pl.headway_s
      << " s, k = " << pl.gain_per_s << " 1/s, speed <= " << pl.max_speed_mps << " m/s, accel "
      << pl.max_accel_mps2 << " / decel " << pl.max_decel_mps2 << " m/s^2, floor "
      << pl.min_distance_m << " m, leader stale after " << pl.leader_max_age_us << " us\n";
  } else {
    o << "platoon: off\n";
  }
  o << "telemetry: " << c.telemetry.url << "\n";
  for (std::size_t i = 0; i < telemetry::kOutputCount; ++i) {
    const auto& out = c.telemetry.outputs[i];
    o << "  " << telemetry::to_string(static_cast<telemetry::Output>(i)) << " -> " << out.name;
    if (!out.enabled) {
      o << " (disabled)";
    } else if (out.max_rate_hz > 0.0) {
      o << " <= " << out.max_rate_hz << " Hz";
    }
    o << "\n";
  }
  o << "storage: gains in " << c.storage.gains_path << ", output-feedback gains in "
    << c.storage.output_gains_path << ", raw learning windows in " << windows_dir(c) << "\n";
}

// The simulator's effects that are on (sim_effects.hpp); nothing when none is.
void describe_effects(std::ostringstream& o, const SimConfig& s) {
  const SimEffects& e = s.effects;
  if (!e.any()) {
    return;
  }
  o << "  effects" << (e.realistic ? " (realistic set)" : "")
    << ": the plant is not the fitted model of eqs. (1)-(2)\n";
  if (e.servo_time_constant_s > 0.0) {
    o << "    servo lag: road wheel tau = " << e.servo_time_constant_s << " s\n";
  }
  if (e.tyre == SimEffects::Tyre::kFiala) {
    o << "    tyres: Fiala brush model, mu = " << e.tyre_friction_mu
      << " (RK4 on the physics step)\n";
  }
  if (e.gyro_bias_radps != 0.0 || e.gyro_bias_walk_radps_per_sqrt_s > 0.0) {
    o << "    gyro bias " << e.gyro_bias_radps << " rad/s, random walk "
      << e.gyro_bias_walk_radps_per_sqrt_s << " rad/s/sqrt(s) (noise " << s.gyro_noise_radps
      << " rad/s)\n";
  }
  if (e.position_noise_correlation_s > 0.0) {
    o << "    position error Gauss-Markov, tau = " << e.position_noise_correlation_s
      << " s, sigma = " << s.position_noise_m << " m\n";
  }
  if (e.position_dropout_probability > 0.0) {
    o << "    fix dropouts p = " << e.position_dropout_probability;
    if (e.position_dropout_burst_s > 0.0) {
      o << " in bursts of " << e.position_dropout_burst_s << " s";
    }
    o << "\n";
  }
  if (e.lateral_gust_n > 0.0) {
    o << "    lateral gusts sigma = " << e.lateral_gust_n
      << " N, tau = " << e.lateral_gust_time_constant_s << " s\n";
  }
  if (e.floor_roughness_radps > 0.0) {
    o << "    floor roughness: white yaw disturbance, " << e.floor_roughness_radps
      << " rad/s per control period\n";
  }
}

// The simulator's section and its scenario.
void describe_sim(std::ostringstream& o, const DaemonConfig& c) {
  const auto& k = c.control;
  if (c.sim) {
    const SimConfig& s = *c.sim;
    o << "sim: plant " << model::to_string(s.plant) << ", physics step " << s.physics_step_s
      << " s (" << static_cast<int>(std::lround(k.sample_time_s / s.physics_step_s))
      << " per tick), position " << s.position_rate_hz << " Hz (noise " << s.position_noise_m
      << " m), IMU " << s.imu_rate_hz << " Hz, learner fed the "
      << (s.learning_state == SimConfig::LearningState::kTruth ? "true state" : "estimate") << ", "
      << s.duration_s << " s\n";
    describe_effects(o, s);
    if (!s.scenario_path.empty()) {
      o << "  scenario " << s.scenario_path << ": " << s.neighbours.size() << " neighbours, "
        << s.requests.size() << " requests\n";
      for (const ScriptedNeighbour& n : s.neighbours) {
        o << "    vehicle " << n.vehicle_id << " lane " << n.lane
          << " from s = " << n.start_position_m << " m, speed " << n.speed_profile.front().second
          << " m/s";
        if (n.speed_profile.size() > 1) {
          o << " -> " << n.speed_profile.back().second
            << " m/s by t = " << n.speed_profile.back().first << " s";
        }
        if (n.trigger_lateral_offset_m > 0.0) {
          o << " (clock starts at " << n.trigger_lateral_offset_m << " m ego side offset)";
        }
        o << "\n";
      }
      describe_requests(o, s.requests);
    }
  }
}

}  // namespace

std::string describe(const DaemonConfig& c) {
  std::ostringstream o;
  o << std::setprecision(6);
  o << "configuration " << c.source_path << (c.sim ? " (simulator)" : " (car)") << "\n";
  describe_devices(o, c);
  describe_control(o, c);
  describe_bins(o, c);
  describe_feedback(o, c);
  describe_safety(o, c);
  describe_io(o, c);
  describe_sim(o, c);
  return o.str();
}

}  // namespace adpilot::runtime
