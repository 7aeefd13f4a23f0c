// config/adpilot.yaml (car) and config/sim.yaml (simulator) → DaemonConfig: the loader, which
// calls one reader per section (config_hardware.cpp, config_control.cpp, config_io.cpp,
// config_scenario.cpp; the typed, range-checked
// access is config_reader.hpp), and the controller's part of a configuration (control_config).
// describe() for --check-config is config_describe.cpp.
//
// Limits live in the core structs' validate() functions where they exist: keys are read with
// their type checked, the section is validated by its owner, and the owner's message (which names
// the field and its range) is re-thrown as a ConfigError at the offending key's line. Keys that
// no core struct validates (devices, lane, control, runtime, storage, sim, the scenario) are
// range-checked while they are read.
#include "adpilot/runtime/daemon_config.hpp"

#include <string>
#include <vector>

#include "config_reader.hpp"

namespace adpilot::runtime {

using config::Reader;

DaemonConfig load_daemon_config(const std::string& path) {
  const YamlReader y(path);
  const Reader r(y);
  y.check_sections(config_keys::kSections);
  DaemonConfig c;
  c.source_path = path;
  read_devices(r, c);
  read_pwm(r, c);  // before control: the steering limit and top speed bound control's keys
  YAML::Node vehicle_node, lane_node;
  read_vehicle_and_lane(r, c, vehicle_node, lane_node);
  read_control(r, c, vehicle_node);
  c.schedule = read_requests(r, y.root(), "schedule");
  for (const ScheduledRequest& s : c.schedule) {
    if (s.after_learning && !c.control.learn) {
      r.fail_key(y.root(), "", "schedule",
                 "after_learning needs control.learn: true (no gain is ever learned)");
    }
  }
  read_safety(r, c);
  read_depth(r, c);
  read_platoon(r, c);
  read_estimator(r, c);
  read_telemetry(r, c);
  read_runtime_and_storage(r, c);
  read_sim(r, c);
  read_tick_sync(r, c);
  r.check_no_bad_values();
  return c;
}

const char* uniform_ticks_required_by(const DaemonConfig& c) {
  if (c.control.feedback == ControlConfig::Feedback::kOutput) {
    return "control.feedback: output (Algorithm 4's output history)";
  }
  if (c.control.learn_from == ControlConfig::LearnFrom::kStates) {
    return "control.learn_from: states (Algorithm 2 on the estimator's states)";
  }
  if (c.sim && c.sim->learning_state == SimConfig::LearningState::kTruth) {
    return "sim.learning_state: truth (Algorithm 2 on the simulated states)";
  }
  return nullptr;
}

control::Config control_config(const DaemonConfig& c) {
  control::Config k;
  k.vehicle = c.vehicle;
  k.vehicle_length_m = c.vehicle_length_m;
  k.lane = c.lane;
  k.control = c.control;
  k.schedule = c.schedule;
  if (c.sim) {
    k.schedule.insert(k.schedule.end(), c.sim->requests.begin(), c.sim->requests.end());
    if (c.sim->learning_state == SimConfig::LearningState::kTruth) {
      // The simulator's truth checks Algorithm 2 itself: it is fed the true states.
      k.learning_state = control::Config::LearningState::kSupplied;
      k.control.learn_from = ControlConfig::LearnFrom::kStates;
    }
  }
  k.safety = c.safety;
  k.depth = c.depth;
  k.platoon = c.platoon;
  k.estimator = c.estimator;
  // The gate gives up (re-initialises from the fix) before the position could go stale.
  if (k.estimator.max_gated_gap_us == 0) {
    k.estimator.max_gated_gap_us = c.safety.position_stale_us / 2;
  }
  k.actuation = c.pwm.actuation;
  return k;
}

double bin_design_speed(const DaemonConfig& c, int bin) {
  return control::bin_design_speed(c.control, bin);
}

Eigen::MatrixXd output_feedback_theta(const DaemonConfig& c, double speed_mps) {
  return control::output_feedback_theta(c.vehicle, speed_mps);
}

Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize> output_feedback_k0(const DaemonConfig& c,
                                                                             int bin) {
  return control::output_feedback_k0(c.vehicle, c.control, bin);
}

std::string windows_dir(const DaemonConfig& c) {
  if (!c.storage.windows_dir.empty()) {
    return c.storage.windows_dir;
  }
  const std::string& gains = active_gains_path(c);
  const std::size_t slash = gains.rfind('/');
  if (slash == std::string::npos) {
    return "windows";
  }
  return gains.substr(0, slash + 1) + "windows";
}

const std::string& active_gains_path(const DaemonConfig& c) {
  return c.control.feedback == ControlConfig::Feedback::kOutput ? c.storage.output_gains_path
                                                                : c.storage.gains_path;
}

}  // namespace adpilot::runtime
