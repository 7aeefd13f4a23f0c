// The daemon's whole configuration (config/adpilot.yaml on the car, config/sim.yaml for the
// simulator): devices, PWM calibration, vehicle and lane geometry, control and learning, safety,
// estimation, telemetry, real-time set-up, storage, and (simulator only) the simulated car and
// its sensors. load_daemon_config() reads and validates all of it before anything is enabled;
// every error names the file, the line, the key and the allowed range.
//
// Units are in the field names; YAML keys are the field names (see config/adpilot.yaml, which
// documents every key and its default).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "adpilot/control/config.hpp"
#include "adpilot/drivers/pca9685.hpp"
#include "adpilot/hal/joystick.hpp"
#include "adpilot/ident/output_error.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/log_priority.hpp"
#include "adpilot/runtime/realtime.hpp"
#include "adpilot/runtime/sim_effects.hpp"
#include "adpilot/telemetry/config.hpp"

namespace adpilot::runtime {

// devices: where the hardware is. The simulator replaces serial_device with its pty and the
// i2c bus with the mock PCA9685, whatever is written here.
struct DevicesConfig {
  std::string serial_device =
      "/dev/ttyACM0";                     // Marvelmind modem/hedgehog (prefer /dev/serial/by-id)
  std::uint32_t serial_baud = 115200;     // ignored by USB CDC; 500000 for a UART hedgehog
  std::uint8_t hedgehog_address = 0;      // 0 = any hedgehog, else only this address
  std::string i2c_device = "/dev/i2c-1";  // Jetson AGX Xavier header pins 3/5: /dev/i2c-8
  std::uint8_t pca9685_address = 0x40;    // 7-bit address, 0x03..0x77
  int steering_channel = 0;               // PCA9685 channel 0..15
  int throttle_channel = 1;               // PCA9685 channel 0..15, != steering_channel
  std::string joystick_device;            // e.g. /dev/input/js0; empty = no joystick
  hal::JoystickMapping joystick;
};

// pwm: the chip (frequency, oscillator calibration) and the car's servo / ESC calibration.
struct PwmConfig {
  drivers::Pca9685Config chip;
  actuation::ActuationConfig actuation;
};

// The controller's sections (control/config.hpp), under their runtime names.
using control::ControlConfig;
using control::DepthConfig;
using control::LaneConfig;
using control::OutputFeedbackConfig;
using control::SafetyConfig;
using control::ScheduledRequest;

// A static obstacle the simulated depth camera sees (scenario file `obstacles:`).
struct SimObstacle {
  int lane = 0;
  double position_m = 0.0;  // along-road s of its rear face
};

// runtime: real-time set-up and loop behaviour.
struct RuntimeConfig {
  RealtimeRequest realtime;      // policy enforce/warn, mlockall, prefault, priority, affinity
  double health_rate_hz = 2.0;   // health_t window
  double watchdog_margin = 0.5;  // WATCHDOG=1 every margin·WatchdogSec (systemd)
  // The least important priority the car's log writes (runtime/journal_log.hpp).
  LogPriority log_level = LogPriority::kInfo;
  // runtime.tick_sync: each tick just after a position fix's expected arrival
  // (runtime/fix_sync.hpp), or on the plain grid. Default: fix on the car (no sim section), grid
  // in the simulator and with what needs ticks t_s apart (uniform_ticks_required_by; an explicit
  // fix with it is refused).
  enum class TickSync { kGrid, kFix } tick_sync = TickSync::kFix;
  double tick_margin_s = 0.002;  // runtime.tick_margin_s: after the expected arrival; [0, 0.05]
};

// storage: persistent files.
struct StorageConfig {
  std::string gains_path = "/var/lib/adpilot/gains.txt";
  // The output-feedback gains K̃ (6 entries) live in their own file, so switching
  // control.feedback never discards the other mode's learned gains. Default: gains_path with
  // "-output" before its extension.
  std::string output_gains_path;
  // Raw learning windows (ident/raw_window.hpp), one CSV file per learning attempt, written by
  // a helper thread. Empty (the default): "windows" in the directory of the active gain file
  // (windows_dir()). Created when missing.
  std::string windows_dir;
};

// A scripted neighbour vehicle (simulator): piecewise-linear speed profile over sim time.
struct ScriptedNeighbour {
  std::int32_t vehicle_id = 2;
  int lane = 1;
  double start_position_m = 0.0;  // along-road s at t = 0
  // (time_s, speed_mps) knots, times increasing; speed held after the last knot.
  std::vector<std::pair<double, double>> speed_profile;
  // If > 0: the profile's time 0 is when the simulated ego car first moves this far sideways
  // from its start lane's centre line (it has begun a lane change), so "a follower in the target
  // lane that speeds up mid-change" is scriptable; until then the first knot's speed holds.
  // 0: the profile runs on simulation time from the start.
  double trigger_lateral_offset_m = 0.0;
};

// sim: only in the simulator's configuration.
struct SimConfig {
  model::Discretisation plant = model::Discretisation::kZeroOrderHold;  // lateral dynamics
  double physics_step_s = 0.083 / 8;   // integration substep (<= sample_time_s)
  double speed_time_constant_s = 0.2;  // first-order lag of the speed behind the ESC command
  double initial_x1_m = 0.0;           // start offset from the start lane's centre (x1)
  double initial_heading_rad = 0.0;
  // Simulated Marvelmind: rates and 1σ noise (0 = exact values, still quantised to mm).
  double position_rate_hz = 16.0;
  double imu_rate_hz = 100.0;
  double position_noise_m = 0.0;
  double gyro_noise_radps = 0.0;
  double position_latency_s = 0.0;  // age of a fix when its frame is written
  // The simulated car's departures from eqs. (1)–(2) and from white sensor noise (all off by
  // default; sim_effects.hpp). A scenario's `sim:` block may change them and the noise levels
  // above: it starts from what the configuration file set (file_effects), so one scenario's
  // block never carries over to the next (load_scenario).
  SimEffects effects;
  struct FileEffects {
    double position_noise_m = 0.0, gyro_noise_radps = 0.0, position_latency_s = 0.0;
    SimEffects effects;
  } file_effects;
  std::uint64_t seed = 7;
  // What the learner is fed in the simulator: the estimator's states (as on the car) or the
  // simulated car's true lateral state (to check the learning path against K*).
  enum class LearningState { kEstimate, kTruth } learning_state = LearningState::kEstimate;
  double neighbour_rate_hz = 10.0;
  std::vector<ScriptedNeighbour> neighbours;  // from the scenario file
  std::vector<SimObstacle> obstacles;         // from the scenario file (depth camera)
  // From the scenario file: this scripted neighbour also broadcasts leader_t (V2V) and the
  // platoon mode follows it (sets platoon.enabled and platoon.leader_id); -1 = none.
  std::int32_t platoon_leader_id = -1;
  double depth_rate_hz = 15.0;             // simulated depth_t publication
  double depth_max_range_m = 4.0;          // what the simulated camera reports for "nothing"
  std::vector<ScheduledRequest> requests;  // scenario requests (added to control's schedule)
  double duration_s = 60.0;                // headless run length
  std::string scenario_path;               // where neighbours/requests came from, for logs
};

struct DaemonConfig {
  std::string source_path;  // the file it was loaded from
  DevicesConfig devices;
  PwmConfig pwm;
  model::LateralParams vehicle;   // physical car (sample_time_s = control.sample_time_s)
  double vehicle_length_m = 0.5;  // body length (L default); the hedgehog sits at its centre
  LaneConfig lane;
  ControlConfig control;
  // control.identify, control.servo_time_constant_s: what the raw window's identification fits
  // (ident/output_error.hpp); only `fit` and `servo_time_constant_s` come from the file.
  ident::OutputErrorOptions identification;
  std::vector<ScheduledRequest> schedule;  // lane-change requests from the config
  SafetyConfig safety;
  DepthConfig depth;
  // platoon: after a completed lane change, follow the V2V leader (leader_t) in the new lane with
  // the report's car-following controller scaled to this car (report part 3).
  follow::PlatoonConfig platoon;
  estimation::PoseFilterConfig estimator;
  telemetry::TelemetryConfig telemetry;
  RuntimeConfig runtime;
  StorageConfig storage;
  std::optional<SimConfig> sim;  // present only when the file has a `sim:` section
};

// Reads `path` and validates everything, including the cross-field rules (channels distinct,
// physics step divides the sample time, start lane < lane count, bins cover the cruise and
// follow speeds, ...). Throws ConfigError("FILE:LINE: section.key: what, allowed range").
// A `sim.scenario` key names a scenario file (relative to the config file's directory) whose
// `neighbours:` and `requests:` are loaded into `sim`; its errors name that file.
DaemonConfig load_daemon_config(const std::string& path);

// Replaces the simulator's neighbours, requests (and duration, when the file has one) with
// those of the scenario file at `path` (adpilotd --sim --scenario). Throws ConfigError naming
// that file, line and key; or when `config` has no `sim:` section.
void load_scenario(const std::string& path, DaemonConfig& config);

// One human-readable summary of what the configuration will do (for --check-config), including
// the closed-loop spectral radius of K0 on the nominal model of the configured car at each bin's
// speed (reported, not enforced: the model is nominal, the learner needs only a stabilising K0).
std::string describe(const DaemonConfig& config);

// The controller's part of a configuration (control/config.hpp): the sections it reads, the
// schedule followed by the simulator's scenario requests, and where its learning samples come
// from (sim.learning_state). Setup only.
control::Config control_config(const DaemonConfig& config);

// What needs every tick t_s apart (runtime.tick_sync: grid): Algorithm 2 on the estimator's
// states (control.learn_from: states, or the simulator's truth) and Algorithm 4's output history
// (control.feedback: output). nullptr when fix-synchronous ticks are allowed.
const char* uniform_ticks_required_by(const DaemonConfig& config);

// The design quantities of control/config.hpp on a whole configuration.
double bin_design_speed(const DaemonConfig& config, int bin);

Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize> output_feedback_k0(
    const DaemonConfig& config, int bin);
Eigen::MatrixXd output_feedback_theta(const DaemonConfig& config, double speed_mps);

// The gain file of the configured feedback mode.
const std::string& active_gains_path(const DaemonConfig& config);

// Where raw learning windows go: storage.windows_dir, else "windows" beside the active gain file.
std::string windows_dir(const DaemonConfig& config);

}  // namespace adpilot::runtime
