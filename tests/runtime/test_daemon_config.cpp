// The daemon's configuration loader: the shipped files load with the values written in them,
// broken inputs give errors naming file, line, key and allowed range, and describe() reports
// K0's closed-loop spectral radius (checked against SciPy).
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include "adpilot/adp/initial_gain.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/safety/gap_checker.hpp"
#include "support/config_edit.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot;
using Catch::Matchers::Contains;

namespace {

// config/adpilot.yaml with the report's Table 2 K0 written in (its known answers below).
std::string with_report_k0() {
  return test::replace_once(adpilot::test::read_file(adpilot::test::config_dir() + "/adpilot.yaml"),
                            "  k0: kinematic ", "  k0: [0.0047, -0.0447, 2.0002, 0.0002] ");
}
// The rho(A - B K0) describe() prints for the bin whose centre speed is `speed`.
double rho_at(const std::string& text, const std::string& speed) {
  const std::regex re("at " + speed + " m/s: rho\\(A - B K0\\) = ([0-9.eE+-]+)");
  std::smatch m;
  REQUIRE(std::regex_search(text, m, re));
  return std::stod(m[1]);
}
}  // namespace

TEST_CASE("The car's configuration loads with the values written in it") {
  const auto c = runtime::load_daemon_config(adpilot::test::config_dir() + "/adpilot.yaml");
  CHECK(c.devices.i2c_device == "/dev/i2c-8");
  CHECK(c.devices.serial_device.find("/dev/serial/by-id/") == 0);
  CHECK(c.devices.pca9685_address == 0x40);
  CHECK(c.devices.steering_channel == 0);
  CHECK(c.devices.throttle_channel == 1);
  CHECK(c.devices.joystick.manual_button == 4);
  CHECK(c.pwm.chip.frequency_hz == 50.0);
  CHECK(c.pwm.actuation.esc.neutral_dwell_s == 0.1);
  CHECK(c.vehicle.mass_kg == 3.0);
  CHECK(c.vehicle.sample_time_s == 0.083);  // from control.sample_time_s
  CHECK(c.vehicle_length_m == 0.5);
  CHECK(c.lane.count == 2);
  CHECK(c.lane.convention == estimation::LateralConvention::kModelYLeft);
  CHECK(c.estimator.lateral_convention == estimation::LateralConvention::kModelYLeft);
  // k0: kinematic — the LQR gain of the kinematic bicycle model at the cruise speed, from the
  // configured wheelbase, sample time and weights (adp::kinematic_initial_gain, tested there).
  CHECK(c.control.k0_source == runtime::ControlConfig::K0Source::kKinematic);
  CHECK(c.control.k0 ==
        adp::kinematic_initial_gain(c.vehicle.cg_to_front_m + c.vehicle.cg_to_rear_m, 0.3, 0.083,
                                    1.0, 1.0, 1.0));
  CHECK(c.control.k0(1) == 0.0);
  CHECK(c.control.k0(3) == 0.0);
  CHECK(c.control.r == 1.0);
  CHECK(c.control.trial.duration_s == 10.0);
  CHECK(c.control.trial.max_offset_m == 0.1);
  CHECK(c.control.trial.max_heading_rad == 0.2);
  CHECK(c.control.trial.cost_factor == 3.0);
  CHECK(c.control.trial.wait_s == 10.0);
  CHECK(c.identification.fit ==
        std::vector<adpilot::ident::FitParameter>{adpilot::ident::FitParameter::kCornering});
  CHECK(c.identification.servo_time_constant_s == 0.0);
  CHECK(c.control.exploration.omega_max_rad_s == 30.0);
  CHECK(c.control.speed_bin_edges_mps == std::vector<double>{0.0, 0.4, 1.0});
  CHECK(c.schedule.empty());
  CHECK(c.safety.manoeuvre.gap.headway_s == 0.5);
  CHECK(c.safety.manoeuvre.lane_count == 2);  // from lane.count
  CHECK(c.safety.on_fault == runtime::SafetyConfig::OnFault::kHold);
  // Safe at boot: no autonomy before an operator's ENGAGE, neutral without a heartbeat.
  CHECK_FALSE(c.safety.engage_on_start);
  CHECK(c.safety.command_timeout_us == 2'000'000);
  CHECK(c.estimator.position_gate_chi2 == 13.8);
  CHECK(c.telemetry.outputs[3].name == "ADPILOT_GAP");
  CHECK(c.telemetry.outputs[3].max_rate_hz == 20.0);
  CHECK(c.telemetry.limits.known_vehicle_ids == std::vector<std::int32_t>{2, 3, 4});
  CHECK(c.telemetry.limits.max_rate_hz[1] == 100.0);  // command
  CHECK(c.telemetry.auth.enabled);                    // the car ships with auth on
  CHECK(c.telemetry.auth.key_file == "/etc/adpilot/fleet.key");
  CHECK(c.telemetry.auth.sender_ids == std::vector<std::int32_t>{200});
  CHECK(c.telemetry.auth.accept_unauthenticated_stop);
  CHECK_FALSE(c.telemetry.auth.require_leader);
  CHECK(c.runtime.realtime.policy == runtime::RealtimePolicy::kWarn);
  CHECK(c.runtime.realtime.fifo_priority == 80);
  CHECK(c.runtime.realtime.cpu_affinity == std::vector<int>{2});
  CHECK(c.storage.gains_path == "/var/lib/adpilot/gains.txt");
  CHECK_FALSE(c.sim.has_value());
}

TEST_CASE("The simulator's configuration and both scenarios load") {
  const auto c = runtime::load_daemon_config(adpilot::test::config_dir() + "/sim.yaml");
  REQUIRE(c.sim.has_value());
  // The simulator outruns the wall clock: no inbound rate limits unless the file sets them.
  CHECK(c.telemetry.limits.max_rate_hz[0] == 0.0);
  CHECK_FALSE(c.telemetry.auth.enabled);
  const auto& s = *c.sim;
  CHECK(s.plant == model::Discretisation::kZeroOrderHold);
  CHECK(s.physics_step_s == 0.010375);
  CHECK(s.seed == 7);
  CHECK(s.learning_state == runtime::SimConfig::LearningState::kTruth);
  CHECK(s.scenario_path == adpilot::test::config_dir() + "/scenarios/learn_and_change.yaml");
  CHECK(s.duration_s == 45.0);  // the scenario's duration_s overrides sim.duration_s
  REQUIRE(s.neighbours.size() == 2);
  CHECK(s.neighbours[1].vehicle_id == 3);
  CHECK(s.neighbours[1].lane == 1);
  CHECK(s.neighbours[1].start_position_m == -20.0);
  REQUIRE(s.requests.size() == 1);
  CHECK(s.requests[0].request == safety::Request::kChangeLeft);
  CHECK(s.requests[0].after_learning);
  CHECK(s.requests[0].time_s == 2.0);
  CHECK(c.storage.gains_path == "results/sim-gains.txt");
  CHECK(c.safety.on_fault == runtime::SafetyConfig::OnFault::kExit);
  CHECK(c.vehicle.speed_mps == 0.3);

  // The abort scenario through an absolute path.
  test::TempDir dir;
  const auto text =
      test::replace_once(adpilot::test::read_file(adpilot::test::config_dir() + "/sim.yaml"),
                         "scenario: scenarios/learn_and_change.yaml",
                         "scenario: " + adpilot::test::config_dir() + "/scenarios/abort.yaml");
  const auto a = runtime::load_daemon_config(dir.write("sim.yaml", text));
  REQUIRE(a.sim->neighbours.size() == 2);
  const auto& f = a.sim->neighbours[1];
  CHECK(f.start_position_m == -1.5);
  CHECK(f.trigger_lateral_offset_m == 0.05);
  CHECK(f.speed_profile == std::vector<std::pair<double, double>>{{0.0, 0.3}, {0.5, 0.9}});
  CHECK(a.sim->duration_s == 25.0);
}

TEST_CASE("runtime.tick_sync is fix on the car by default, grid in the simulator and with states") {
  test::TempDir dir;
  const std::string car = test::read_file(test::config_dir() + "/adpilot.yaml");
  const auto shipped = runtime::load_daemon_config(test::config_dir() + "/adpilot.yaml");
  CHECK(shipped.runtime.tick_sync == runtime::RuntimeConfig::TickSync::kFix);
  CHECK(shipped.runtime.tick_margin_s == 0.002);
  // Left out: the car's default is fix ...
  const std::string no_key =
      test::replace_once(test::replace_once(car, "  tick_sync: fix ", "  # tick_sync "),
                         "  tick_margin_s: 0.002 ", "  # margin ");
  CHECK(runtime::load_daemon_config(dir.write("car.yaml", no_key)).runtime.tick_sync ==
        runtime::RuntimeConfig::TickSync::kFix);
  // ... grid when the car learns from the estimator's states or feeds back outputs (both assume
  // ticks t_s apart), and in the simulator.
  const std::string states =
      test::replace_once(no_key, "  learn_from: window ", "  learn_from: states ");
  CHECK(runtime::load_daemon_config(dir.write("states.yaml", states)).runtime.tick_sync ==
        runtime::RuntimeConfig::TickSync::kGrid);
  const std::string output =
      test::replace_once(no_key, "  feedback: state\n", "  feedback: output\n");
  CHECK(runtime::load_daemon_config(dir.write("output.yaml", output)).runtime.tick_sync ==
        runtime::RuntimeConfig::TickSync::kGrid);
  const auto sim = runtime::load_daemon_config(test::config_dir() + "/sim.yaml");
  CHECK(sim.runtime.tick_sync == runtime::RuntimeConfig::TickSync::kGrid);
  // adpilotd --check-config says which.
  CHECK_THAT(runtime::describe(shipped), Contains("ticks: fix-synchronous") && Contains("2 ms"));
  CHECK_THAT(runtime::describe(sim), Contains("ticks: on the grid"));
}

TEST_CASE("Left-out optional sections and keys take the struct defaults") {
  const std::string text =
      "devices: {serial_device: /dev/ttyACM0, i2c_device: /dev/i2c-1}\n"
      "vehicle: {mass_kg: 3.0, yaw_inertia_kgm2: 0.077, cornering_front_n_per_rad: 5.0,\n"
      "          cornering_rear_n_per_rad: 5.0, cg_to_front_m: 0.156, cg_to_rear_m: 0.156}\n"
      "lane: {width_m: 0.3, count: 4}\n"
      "control: {sample_time_s: 0.05, k0: [0.0047, -0.0447, 2.0002, 0.0002],\n"
      "          q_diag: [1, 1, 1, 1], r_diag: [2]}\n"
      "exploration: {amplitude_rad: 0.1, omega_min_rad_s: 0.5, omega_max_rad_s: 30.0, count: 3,"
      " seed: 4}\n"
      "storage: {gains_path: gains.txt}\n";
  test::TempDir dir;
  const auto c = runtime::load_daemon_config(dir.write("min.yaml", text));
  const runtime::DaemonConfig d;
  CHECK_FALSE(c.safety.engage_on_start);  // a left-out key never engages autonomy at start
  CHECK(c.devices.pca9685_address == d.devices.pca9685_address);
  CHECK(c.pwm.actuation.steering.centre_pulse_us == d.pwm.actuation.steering.centre_pulse_us);
  CHECK(c.vehicle.speed_mps == d.control.cruise_speed_mps);  // nominal speed = cruise speed
  CHECK(c.vehicle.sample_time_s == 0.05);
  CHECK(c.control.r == 2.0);
  CHECK(c.control.learning_samples == d.control.learning_samples);
  CHECK(c.control.speed_bin_edges_mps == d.control.speed_bin_edges_mps);
  CHECK(c.safety.manoeuvre.dwell_s == d.safety.manoeuvre.dwell_s);
  CHECK(c.safety.manoeuvre.lane_count == 4);
  CHECK(c.telemetry.limits.lane_count == 4);  // max(default 3, lane.count)
  CHECK(c.telemetry.url == d.telemetry.url);
  CHECK_FALSE(c.telemetry.auth.enabled);              // default: off (the simulator)
  CHECK(c.telemetry.limits.max_rate_hz[0] == 500.0);  // no sim: section: the car's defaults
  CHECK(c.runtime.realtime.fifo_priority == d.runtime.realtime.fifo_priority);
  CHECK(c.estimator.fix_stale_limit_us == d.estimator.fix_stale_limit_us);
  CHECK_FALSE(c.sim.has_value());
}

namespace {
struct Broken {
  const char* file;     // adpilot.yaml | sim.yaml | scenario
  const char* from;     // text replaced ...
  const char* to;       // ... by this
  const char* key;      // the key path the error must name
  const char* allowed;  // and the allowed range / choices it must state
  const char* marker;   // text on the expected line (nullptr: `to`)
};
// The scenario the scenario cases edit (the abort scenario's neighbours and request).
const char* kScenario =
    "neighbours:\n"
    "  - id: 2\n"
    "    lane: 0\n"
    "    start_position_m: 20.0\n"
    "    speed_profile: [[0.0, 0.3]]\n"
    "  - id: 3\n"
    "    lane: 1\n"
    "    start_position_m: -1.5\n"
    "    speed_profile: [[0.0, 0.3], [0.5, 0.9]]\n"
    "    trigger_lateral_offset_m: 0.05\n"
    "requests:\n"
    "  - {time_s: 2.0, request: left, after_learning: true}\n";
}  // namespace

TEST_CASE("Broken configurations name file, line, key and allowed range") {
  const Broken cases[] = {
      {"adpilot.yaml", "  hedgehog_address: 0 ", "  colour: red\n  hedgehog_address: 0 ",
       "devices.colour", "unknown key (known: serial_device", "colour: red"},
      {"adpilot.yaml", "  serial_baud: 115200", "  serial_baud: fast", "devices.serial_baud",
       "[1200, 4000000]", nullptr},
      {"adpilot.yaml", "pca9685_address: 0x40", "pca9685_address: 0x78", "devices.pca9685_address",
       "[3, 119]", nullptr},
      {"adpilot.yaml", "pca9685_address: 0x40", "pca9685_address: 0xZZ", "devices.pca9685_address",
       "not an integer; allowed [3, 119]", nullptr},
      {"adpilot.yaml", "throttle_channel: 1 ", "throttle_channel: 0 ", "devices.throttle_channel",
       "[0, 15]", nullptr},
      {"adpilot.yaml", "    estop_button: 1 ", "    estop_button: 4 ",
       "devices.joystick.estop_button", "distinct buttons 0..31", nullptr},
      {"adpilot.yaml", "frequency_hz: 50.0", "frequency_hz: 2000.0", "pwm.chip.frequency_hz",
       "prescale range 3..255", nullptr},
      {"adpilot.yaml", "limit_deg: 30.0", "limit_deg: 45.0", "pwm.steering.limit_deg", "(0, 30]",
       nullptr},
      {"adpilot.yaml", "neutral_dwell_s: 0.1 ", "neutral_dwell_s: 0.01 ", "pwm.esc.neutral_dwell_s",
       ">= 0.06", nullptr},
      {"adpilot.yaml", "  mass_kg: 3.0 ", "  mass_kg: 0.0 ", "vehicle.mass_kg", "[0.05, 5000]",
       nullptr},
      {"adpilot.yaml", "  cg_to_rear_m: 0.156 ", "  cg_to_rear_m: [1] ", "vehicle.cg_to_rear_m",
       "is not a finite number; cg_to_rear_m = nan is outside [0.001, 10]", nullptr},
      {"adpilot.yaml", "max_age_us: 200000 ", "max_age_us: soon ", "safety.gap.max_age_us",
       "'soon' is not an integer; max_age_us must be in (0, 10000000] us", nullptr},
      {"adpilot.yaml", "start_lane: 0 ", "start_lane: 2 ", "lane.start_lane", "[0, 1]", nullptr},
      {"adpilot.yaml", "convention: model_y_left ", "convention: left ", "lane.convention",
       "model_y_left, report_eq3", nullptr},
      {"adpilot.yaml", "sample_time_s: 0.083 ", "sample_time_s: 2 ", "control.sample_time_s",
       "[0.001, 1]", nullptr},
      {"adpilot.yaml", "speed_bin_edges_mps: [0.0, 0.4, 1.0]",
       "speed_bin_edges_mps: [0.0, 0.4, 0.3]", "control.speed_bin_edges_mps", "strictly increasing",
       nullptr},
      {"adpilot.yaml", "speed_bin_edges_mps: [0.0, 0.4, 1.0]", "speed_bin_edges_mps: [0.0, 0.4]",
       "control.speed_bin_edges_mps", "covers cruise_speed_mps and follow_speed_mps", nullptr},
      {"adpilot.yaml", "follow_speed_mps: 0.5 ", "follow_speed_mps: 1.5 ",
       "control.follow_speed_mps", "[0.01, 1]", nullptr},
      {"adpilot.yaml", "    duration_s: 10.0 ", "    duration_s: 601 ", "control.trial.duration_s",
       "[0, 600]", nullptr},
      {"adpilot.yaml", "    wait_s: 10.0 ", "    wait_s: -1 ", "control.trial.wait_s", "[0, 600]",
       nullptr},
      {"adpilot.yaml", "  tick_margin_s: 0.002 ", "  tick_margin_s: 0.06 ", "runtime.tick_margin_s",
       "[0, 0.05]", nullptr},
      {"adpilot.yaml", "  tick_sync: fix ", "  tick_sync: fixes ", "runtime.tick_sync", "grid, fix",
       nullptr},
      {"adpilot.yaml", "  learn_from: window ", "  learn_from: states ", "runtime.tick_sync",
       "fix needs state feedback learning from raw windows, not control.learn_from: states",
       "tick_sync: fix"},
      {"adpilot.yaml", "  identify: c ", "  identify: c,k ", "control.identify",
       "unknown parameter 'k' (allowed: c, cf, cr, iz, tau)", nullptr},
      {"adpilot.yaml", "  identify: c ", "  identify: c,tau ", "control.identify",
       "'tau' needs servo_time_constant_s > 0", nullptr},
      {"adpilot.yaml", "  servo_time_constant_s: 0.0 ", "  servo_time_constant_s: 2 ",
       "control.servo_time_constant_s", "[0, 1]", nullptr},
      {"adpilot.yaml", "    max_offset_m: 0.1 ", "    max_offset_m: 0.15 ",
       "control.trial.max_offset_m", "below half the lane width (0.150000 m)", nullptr},
      {"adpilot.yaml", "    cost_factor: 3.0 ", "    cost_factor: 0.5 ",
       "control.trial.cost_factor", "[1, 1e+06]", nullptr},
      {"adpilot.yaml", "    cost_factor: 3.0 ", "    cost_factor: 3.0\n    length_s: 5 ",
       "control.trial.length_s", "unknown key (known: duration_s", "length_s: 5"},
      {"adpilot.yaml", "omega_max_rad_s: 30.0 ", "omega_max_rad_s: 40.0 ",
       "exploration.omega_max_rad_s", "pi/t_s = 37.85", nullptr},
      {"adpilot.yaml", "schedule: []", "schedule:\n  - {time_s: 1.0, request: up}",
       "schedule[0].request", "left, right, cancel", "  - {time_s: 1.0"},
      {"adpilot.yaml", "headway_s: 0.5 ", "headway_s: 12 ", "safety.gap.headway_s", "[0, 10] s",
       nullptr},
      {"adpilot.yaml", "converged_x1_m: 0.03 ", "converged_x1_m: 0.2 ",
       "safety.manoeuvre.converged_x1_m", "lane.width_m / 2", nullptr},
      {"adpilot.yaml", "on_fault: hold ", "on_fault: crash ", "safety.on_fault", "hold, exit",
       nullptr},
      {"adpilot.yaml", "forget_after_us: 2000000 ", "forget_after_us: 100000 ",
       "safety.gap.forget_after_us", "[max_age_us, 60000000] us", nullptr},
      {"adpilot.yaml", "map_x_m: [-50, 50] ", "map_x_m: [50, -50] ", "safety.plausibility.map_x_m",
       "min < max", nullptr},
      {"adpilot.yaml", "map_y_m: [-50, 50] ", "map_y_m: [1, 50] ", "safety.plausibility.map_y_m",
       "lane 0's centre y = 0.000000 m is outside the map", nullptr},
      {"adpilot.yaml", "max_speed_mps: 2.0 ", "max_speed_mps: 0 ",
       "safety.plausibility.max_speed_mps", "[0.01, 20]", nullptr},
      {"adpilot.yaml", "hold_us: 1000000 ", "hold_us: -5 ", "safety.plausibility.hold_us",
       "[0, 60000000]", nullptr},
      {"adpilot.yaml", "position_std_m: 0.02 ", "position_std_m: 2.0 ", "estimator.position_std_m",
       "(0, 1] m", nullptr},
      {"adpilot.yaml", "name: ADPILOT_GAP, max_rate_hz: 20.0", "name: ADPILOT_GAP, max_rate_hz: -1",
       "telemetry.outputs.gap_status.max_rate_hz", "[0, 1e6]", nullptr},
      {"adpilot.yaml", "lane_count: 3 ", "lane_count: 1 ", "telemetry.limits.lane_count",
       "[2, 127]", nullptr},
      {"adpilot.yaml", "sender_ids: [200] ", "sender_ids: [200, 200] ", "telemetry.auth.sender_ids",
       "distinct", nullptr},
      {"adpilot.yaml", "sender_ids: [200] ", "sender_ids: [] ", "telemetry.auth.sender_ids",
       "1..16", nullptr},
      {"adpilot.yaml", "      command: 100.0", "      command: 0.5", "telemetry.limits.max_rate_hz",
       "[1, 1e6]", nullptr},
      {"adpilot.yaml", "require_leader: false ", "require_leader: maybe ",
       "telemetry.auth.require_leader", "true", nullptr},
      {"adpilot.yaml", "fifo_priority: 80 ", "fifo_priority: 120 ", "runtime.fifo_priority",
       "[0, 99]", nullptr},
      {"adpilot.yaml", "realtime_policy: warn ", "realtime_policy: maybe ",
       "runtime.realtime_policy", "enforce, warn", nullptr},
      {"adpilot.yaml", "  feedback: state", "  feedback: velocity", "control.feedback",
       "state, output", nullptr},
      {"adpilot.yaml", "    epsilon: 1.0e-5 ", "    k0: [1, 2, 3]\n    epsilon: 1.0e-5 ",
       "control.output_feedback.k0", "expected 6", nullptr},
      {"adpilot.yaml", "    rank_tolerance: 1.0e-13 ", "    rank_tolerance: 0.5 ",
       "control.output_feedback.rank_tolerance", "[1e-16, 0.01]", nullptr},
      {"adpilot.yaml", "gains_path: /var/lib/adpilot/gains.txt  #",
       "gains_path: /var/lib/adpilot/gains.txt\n  output_gains_path: /var/lib/adpilot/gains.txt  #",
       "storage.output_gains_path", "must differ from gains_path",
       "output_gains_path: /var/lib/adpilot/gains.txt"},
      {"adpilot.yaml", "  headway_s: 1.0 ", "  headway_s: 9.0 ", "platoon.headway_s", "[0.1, 5]",
       nullptr},
      {"adpilot.yaml", "  min_distance_m: 0.6 ", "  min_distance_m: 0.9 ", "platoon.min_distance_m",
       "below standstill_m", nullptr},
      {"scenario", "requests:\n", "platoon_leader_id: 4\nrequests:\n", "platoon_leader_id",
       "not the id of one of this scenario's neighbours", nullptr},
      {"adpilot.yaml", "gains_path: /var/lib/adpilot/gains.txt", "gains_path: \"\"",
       "storage.gains_path", "must not be empty", nullptr},
      {"sim.yaml", "physics_step_s: 0.010375 ", "physics_step_s: 0.01 ", "sim.physics_step_s",
       "sample_time_s / n for an integer n", nullptr},
      {"sim.yaml", "physics_step_s: 0.010375 ", "physics_step_s: 0.1 ", "sim.physics_step_s",
       "[1e-05, 0.083]", nullptr},
      {"sim.yaml", "learning_state: truth ", "learning_state: oracle ", "sim.learning_state",
       "estimate, truth", nullptr},
      {"scenario", "speed_profile: [[0.0, 0.3], [0.5, 0.9]]",
       "speed_profile: [[0.0, 0.3], [0.5, 0.9], [0.4, 1.0]]", "neighbours[1].speed_profile[2]",
       "time_s >= 0 increasing", nullptr},
      {"scenario", "request: left", "request: straight", "requests[0].request",
       "left, right, cancel", nullptr},
      {"scenario", "    lane: 1\n", "    lane: 5\n", "neighbours[1].lane", "[0, 1]", nullptr},
      {"scenario", "  - id: 3\n", "  - id: 9\n", "neighbours[1].id", "distinct ids of [2, 3, 4]",
       nullptr},
      {"scenario", "    trigger_lateral_offset_m: 0.05\n",
       "    trigger_lateral_offset_m: 0.05\n    speed: 1\n", "neighbours[1].speed",
       "unknown key (known: id, lane", "    speed: 1"},
  };
  REQUIRE(std::size(cases) >= 15);
  const std::string car = adpilot::test::read_file(adpilot::test::config_dir() + "/adpilot.yaml");
  const std::string sim = adpilot::test::read_file(adpilot::test::config_dir() + "/sim.yaml");
  for (const Broken& b : cases) {
    test::TempDir dir;
    const std::string file = b.file;
    std::string edited, path, name;
    if (file == "scenario") {
      edited = test::replace_once(kScenario, b.from, b.to);
      name = "broken_scenario.yaml";
      path = dir.write(name, edited);
      dir.write("sim.yaml",
                test::replace_once(sim, "scenario: scenarios/learn_and_change.yaml",
                                   "scenario: " + name));  // relative to the config's directory
      path = dir.path() + "/sim.yaml";
    } else {
      edited = test::replace_once(file == "sim.yaml" ? sim : car, b.from, b.to);
      name = file;
      path = dir.write(name, edited);
    }
    const int line = test::line_of(edited, b.marker != nullptr ? b.marker : b.to);
    const std::string e = test::config_error_of(path);
    INFO(b.key << " -> " << e);
    CHECK_THAT(e, Contains(name + ":" + std::to_string(line) + ": "));
    CHECK_THAT(e, Contains(b.key));
    CHECK_THAT(e, Contains(b.allowed));
  }
}

TEST_CASE("Missing sections, keys and files are reported") {
  const std::string car = adpilot::test::read_file(adpilot::test::config_dir() + "/adpilot.yaml");
  test::TempDir dir;
  {
    const auto text = test::replace_once(car, "storage:\n", "unused:\n");
    CHECK_THAT(test::config_error_of(dir.write("a.yaml", text)),
               Contains("a.yaml:" + std::to_string(test::line_of(text, "unused:")) + ": unused") &&
                   Contains("unknown section"));
  }
  {
    const auto text = test::replace_once(car, "  i2c_device: /dev/i2c-8", "  # no i2c device");
    CHECK_THAT(test::config_error_of(dir.write("b.yaml", text)),
               Contains("devices.i2c_device: missing key"));
  }
  {
    const auto text = car.substr(0, car.find("storage:\n"));
    CHECK_THAT(test::config_error_of(dir.write("c.yaml", text)),
               Contains("c.yaml: storage: missing section"));
  }
  {
    const std::string sim = adpilot::test::read_file(adpilot::test::config_dir() + "/sim.yaml");
    const auto text = test::replace_once(sim, "scenario: scenarios/learn_and_change.yaml",
                                         "scenario: nowhere.yaml");
    CHECK_THAT(test::config_error_of(dir.write("d.yaml", text)),
               Contains(dir.path() + "/nowhere.yaml") && Contains("cannot open"));
  }
  {
    // brake_s is not checked without brake_before_reverse, but a non-number is still an error.
    auto text =
        test::replace_once(car, "brake_before_reverse: true ", "brake_before_reverse: false ");
    text = test::replace_once(text, "brake_s: 0.3 ", "brake_s: long ");
    CHECK_THAT(test::config_error_of(dir.write("e.yaml", text)),
               Contains("e.yaml:" + std::to_string(test::line_of(text, "brake_s: long")) +
                        ": pwm.esc.brake_s: 'long' is not a finite number"));
  }
  CHECK_THAT(test::config_error_of("/nonexistent/adpilot.yaml"), Contains("cannot open"));
}

// Reproduces a gap: the leader check ran only after the neighbours, and a scenario without any
// returned before it, so a platoon leader that can never send a leader_t was accepted.
TEST_CASE("A scenario's platoon_leader_id must be one of its neighbours even when it has none") {
  const std::string sim = adpilot::test::read_file(adpilot::test::config_dir() + "/sim.yaml");
  test::TempDir dir;
  const std::string scenario = "duration_s: 5.0\nplatoon_leader_id: 4\n";
  dir.write("leader_only.yaml", scenario);
  const std::string path =
      dir.write("sim.yaml", test::replace_once(sim, "scenario: scenarios/learn_and_change.yaml",
                                               "scenario: leader_only.yaml"));
  const std::string e = test::config_error_of(path);
  INFO(e);
  CHECK_THAT(e, Contains("leader_only.yaml:" +
                         std::to_string(test::line_of(scenario, "platoon_leader_id")) +
                         ": platoon_leader_id"));
  CHECK_THAT(e, Contains("not the id of one of this scenario's neighbours"));
}

TEST_CASE("describe() reports K0's closed-loop spectral radius per speed bin") {
  // Known answers: rho(A_d - B_d K0) for the report's K0 on the default car (config/adpilot.yaml)
  // with the exact ZOH discretisation at t_s = 0.083 s, computed with SciPy 1.17.1 / NumPy 2.4.6
  // (scipy.linalg.expm of [[Ac, Bc], [0, 0]]·t_s, then max |numpy.linalg.eigvals|):
  //   V = 0.2 m/s: 0.9999608190, 0.3 m/s: 0.9999410958, 0.7 m/s: 0.9998612939.
  test::TempDir report_k0_dir;
  const auto c = runtime::load_daemon_config(report_k0_dir.write("adpilot.yaml", with_report_k0()));
  REQUIRE(c.control.k0_source == runtime::ControlConfig::K0Source::kGiven);
  const std::string text = runtime::describe(c);
  CHECK(rho_at(text, "0.2") == Approx(0.9999608190).margin(2e-10));
  CHECK(rho_at(text, "0.7") == Approx(0.9998612939).margin(2e-10));
  CHECK_THAT(text, Contains("/var/lib/adpilot/gains.txt") && Contains("/dev/i2c-8") &&
                       Contains("0x40") && Contains("h = 0.5 s"));

  // Bins centred on the cruise speed give the report's-car number at 0.3 m/s.
  test::TempDir dir;
  const auto edited = test::replace_once(with_report_k0(), "speed_bin_edges_mps: [0.0, 0.4, 1.0]",
                                         "speed_bin_edges_mps: [0.2, 0.4, 1.0]");
  const auto c2 = runtime::load_daemon_config(dir.write("bins.yaml", edited));
  CHECK(rho_at(runtime::describe(c2), "0.3") == Approx(0.9999410958).margin(2e-10));
  // Beside it, what the other choice of K0 gives (here the kinematic one: far from 1).
  CHECK_THAT(runtime::describe(c2), Contains("; k0: kinematic would give 0.9"));
  const std::string kin =
      runtime::describe(runtime::load_daemon_config(adpilot::test::config_dir() + "/adpilot.yaml"));
  CHECK_THAT(kin, Contains("(kinematic: LQR of the kinematic bicycle model at 0.3 m/s)") &&
                      Contains("; the report's Table 2 K0 would give 0.99996"));

  const auto s = runtime::load_daemon_config(adpilot::test::config_dir() + "/sim.yaml");
  const std::string st = runtime::describe(s);
  CHECK_THAT(st, Contains("learn_and_change.yaml: 2 neighbours, 1 requests") &&
                     Contains("results/sim-gains.txt") && Contains("8 per tick"));
}

TEST_CASE("The abort scenario's follower closes the gap below S_FT only after the change starts") {
  // Second method for the hand computation in config/scenarios/abort.yaml: integrate the loaded
  // speed profile numerically (1 ms steps) against an ego at the cruise speed.
  test::TempDir dir;
  const auto text =
      test::replace_once(adpilot::test::read_file(adpilot::test::config_dir() + "/sim.yaml"),
                         "scenario: scenarios/learn_and_change.yaml",
                         "scenario: " + adpilot::test::config_dir() + "/scenarios/abort.yaml");
  const auto c = runtime::load_daemon_config(dir.write("sim.yaml", text));
  const auto& follower = c.sim->neighbours[1];
  REQUIRE(follower.lane == 1);
  const auto& gap = c.safety.manoeuvre.gap;
  const double ego_speed = c.control.cruise_speed_mps;
  const auto speed_at = [&](double t) {
    const auto& p = follower.speed_profile;
    if (t <= p.front().first) {
      return p.front().second;
    }
    for (std::size_t i = 1; i < p.size(); ++i) {
      if (t <= p[i].first) {
        const double f = (t - p[i - 1].first) / (p[i].first - p[i - 1].first);
        return p[i - 1].second + f * (p[i].second - p[i - 1].second);
      }
    }
    return p.back().second;
  };
  // The two ends of the gap at the request (see the scenario's comment): 1.5 m if the ego had
  // cruised from t = 0, ~1.14 m with the ESC's arming and the speed lag.
  for (const auto& [g0, expected_s] : {std::pair<double, double>{1.5, 0.5 + 0.40 / 0.6},
                                       std::pair<double, double>{1.14, 0.5 + 0.04 / 0.6}}) {
    // Safe to start: the follower cruises at the ego's speed until the trigger.
    CHECK(g0 - safety::safe_distance_m(gap, speed_at(0.0)) >= c.safety.manoeuvre.start_margin_m);
    double g = g0, violated_at = -1.0;
    const double dt = 1e-3;
    for (int k = 0; k < 5000 && violated_at < 0.0; ++k) {
      const double t = k * dt;
      if (g < safety::safe_distance_m(gap, speed_at(t))) {
        violated_at = t;
      }
      g -= 0.5 * (speed_at(t) + speed_at(t + dt) - 2.0 * ego_speed) * dt;  // trapezoid
    }
    CHECK(violated_at == Approx(expected_s).margin(2e-3));
  }
}

TEST_CASE("describe() with output feedback: K~0 = K0 Theta closes the same loop as K0") {
  // With x_k = Θz_k exact on the model, u = −K0Θz is u = −K0x: the z closed loop has the
  // eigenvalues of A − BK0 plus two at 0 (the history's shift), so its spectral radius is the
  // state loop's known answer at the bin's design speed (cruise 0.3 m/s in bin 0; SciPy value in
  // the test above).
  test::TempDir dir;
  const auto edited = test::replace_once(
      test::replace_once(with_report_k0(), "  feedback: state", "  feedback: output"),
      "  tick_sync: fix ", "  tick_sync: grid ");
  const auto c = runtime::load_daemon_config(dir.write("output.yaml", edited));
  REQUIRE(c.control.feedback == runtime::ControlConfig::Feedback::kOutput);
  REQUIRE_FALSE(c.control.output_feedback.has_k0);
  CHECK(c.storage.output_gains_path == "/var/lib/adpilot/gains-output.txt");
  CHECK(runtime::active_gains_path(c) == c.storage.output_gains_path);
  CHECK(runtime::bin_design_speed(c, 0) == 0.3);
  CHECK(runtime::bin_design_speed(c, 1) == 0.5);
  const std::string text = runtime::describe(c);
  const std::regex re(
      "bin 0 at 0.3 m/s: K~0 = \\[[^\\]]+\\] \\(K0 Theta\\), rho of the z closed "
      "loop = ([0-9.eE+-]+) \\(stable\\)");
  std::smatch m;
  REQUIRE(std::regex_search(text, m, re));
  CHECK(std::stod(m[1]) == Approx(0.9999410958).margin(2e-10));
  CHECK_THAT(text, Contains("feedback: OUTPUT"));
  CHECK_THAT(text, Contains("platoon: off"));
  // K~0 = K0·Θ reproduces u = −K0·x on a simulated trajectory of the model.
  model::LateralParams p = c.vehicle;
  p.speed_mps = 0.3;
  const model::LateralModel mdl = model::zoh_lateral_model(p);
  const Eigen::Matrix<double, 1, 6> k0 = runtime::output_feedback_k0(c, 0);
  Eigen::Vector4d x(0.3, 0.0, 0.05, 0.0);
  double u1 = 0.0, u2 = 0.0;
  Eigen::Vector2d y1 = Eigen::Vector2d::Zero(), y2 = Eigen::Vector2d::Zero();
  for (int k = 0; k < 20; ++k) {
    const double u_state = -(c.control.k0 * x)(0, 0);
    if (k >= 2) {
      Eigen::Matrix<double, 6, 1> z;
      z << u1, u2, y1(0), y1(1), y2(0), y2(1);
      CHECK((-(k0 * z)(0, 0)) == Approx(u_state).margin(1e-9));
    }
    const double u = u_state + 0.05 * std::sin(0.7 * k);  // any input: Θ holds for all
    u2 = u1;
    u1 = u;
    y2 = y1;
    y1 << x(0), x(2);
    x = mdl.a * x + mdl.b * u;
  }
  // An explicit K~0 is used as given, in every bin.
  const auto given =
      test::replace_once(edited, "    epsilon: 1.0e-5 ",
                         "    k0: [0.1, 0.0, 1.0, 1.0, -0.2, -0.2]\n    epsilon: 1.0e-5 ");
  const auto c2 = runtime::load_daemon_config(dir.write("given.yaml", given));
  REQUIRE(c2.control.output_feedback.has_k0);
  CHECK(runtime::output_feedback_k0(c2, 1)(0, 2) == 1.0);
}
