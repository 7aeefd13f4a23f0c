// The daemon's functional core (control::Controller) with synthetic inputs: engagement and faults,
// the joystick's manual override and e-stop, and operator requests, without any device or
// simulator.
#include <catch2/catch.hpp>

#include <cmath>

#include "adpilot/control/controller.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/model/lateral.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/gain_store.hpp"
#include "support/k_star.hpp"
#include "support/temp_dir.hpp"

namespace {

using namespace adpilot;

struct Rig {
  test::TempDir dir;
  runtime::DaemonConfig config;
  std::unique_ptr<runtime::GainStore> gains;
  std::unique_ptr<control::Controller> controller;
  safety::NeighbourTable neighbours;
  std::int64_t now_us = 1'000'000;
  double x_m = 0.0;
  bool heartbeat = false;       // an operator command arrives with every tick
  double fix_x_offset_m = 0.0;  // the fix reports the car here (relative to x_m) ...
  double fix_y_m = 0.0;         // ... and at this y
  std::int64_t last_command_us = 0;
  const control::WindowResult* window_result = nullptr;  // the helper's answer, this tick

  Rig() {
    config = runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
    config.storage.gains_path = dir.path() + "/gains.txt";
    gains = std::make_unique<runtime::GainStore>(
        config.storage.gains_path, config.control.speed_bin_edges_mps,
        std::vector<double>(config.control.k0.data(), config.control.k0.data() + 4));
    rebuild();
  }

  // A new controller from `config` (after a test changed it).
  void rebuild() {
    controller =
        std::make_unique<control::Controller>(runtime::control_config(config), gains->schedule());
  }

  // One tick of 83 ms: a fix on the lane-0 centre line (car driving straight at 0.3 m/s) unless
  // `fix` is false, then the controller.
  const control::ControllerOutput& tick(control::OperatorInput op = {}, bool fix = true) {
    now_us += 83'000;
    x_m += 0.3 * 0.083;
    if (fix) {
      estimation::PositionFix f;
      f.utime_us = now_us;
      f.x_m = x_m + fix_x_offset_m;
      f.y_m = fix_y_m;
      f.valid = true;
      controller->add_fix(f);
    }
    neighbours.list_utime_us = now_us;  // a fresh, empty list: no constraint
    control::ControllerInput in;
    in.now_us = now_us;
    in.now_epoch_us = now_us;
    in.dt_s = 0.083;
    in.neighbours = &neighbours;
    in.op = op;
    if (heartbeat) {
      last_command_us = now_us;
    }
    in.last_command_epoch_us = last_command_us;
    in.window_result = window_result;
    return controller->tick(in);
  }
};

}  // namespace

TEST_CASE("the controller engages by itself 1 s after the first fix and drives type 1",
          "[daemon][controller]") {
  Rig rig;
  REQUIRE(rig.config.safety.engage_on_start);
  const auto& first = rig.tick();
  REQUIRE_FALSE(first.engaged);
  REQUIRE(first.actuator.neutral);
  int ticks = 1;
  while (!rig.tick().engaged) {
    ++ticks;
    REQUIRE(ticks < 30);
  }
  // 1 s of fault-free ticks (kAutoReengageUs) at 83 ms: the 13th tick after the first clear one.
  CHECK(ticks == 13);
  const auto& o = rig.tick();
  CHECK(o.command.type == actuation::DrivingType::kLaneChanging);
  CHECK(o.command.speed_mps == Approx(rig.config.control.cruise_speed_mps));
}

TEST_CASE("a stale position disengages at once and re-engages 1 s after fixes return",
          "[daemon][controller][failsafe]") {
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  REQUIRE(rig.controller->output().engaged);
  // Fixes stop: within position_stale_us (300 ms = 4 ticks) the outputs are neutral.
  int t = 0;
  while (!(rig.tick({}, false).active_faults & control::fault::kPositionStale)) {
    ++t;
    REQUIRE(t < 10);
  }
  CHECK(t + 1 <= 4);
  const auto& o = rig.controller->output();
  CHECK(o.actuator.neutral);
  CHECK_FALSE(o.engaged);
  CHECK((o.new_faults & control::fault::kPositionStale) != 0);
  // Fixes come back: cleared, then re-engaged after 1 s clear (engage_on_start).
  int back = 0;
  while (!rig.tick().engaged) {
    ++back;
    REQUIRE(back < 30);
  }
  CHECK(back >= 12);
}

TEST_CASE("a shell fault (I2C) forces neutral even while the estimate is fine",
          "[daemon][controller][failsafe]") {
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  control::ControllerInput in;
  rig.now_us += 83'000;
  in.now_us = rig.now_us;
  in.now_epoch_us = rig.now_us;
  in.neighbours = &rig.neighbours;
  in.shell_faults = control::fault::kI2c;
  const auto& o = rig.controller->tick(in);
  CHECK(o.actuator.neutral);
  CHECK(o.actuator.throttle_pulse_us == rig.config.pwm.actuation.esc.neutral_pulse_us);
  CHECK(o.actuator.steering_pulse_us == rig.config.pwm.actuation.steering.centre_pulse_us);
  CHECK((o.active_faults & control::fault::kI2c) != 0);
}

TEST_CASE("the joystick's deadman overrides autonomy, its e-stop disengages",
          "[daemon][controller][joystick]") {
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  control::JoystickInput js;
  js.connected = true;
  control::OperatorInput op;
  op.joystick = &js;
  rig.tick(op);  // the controller sees the pad once before edges count
  js.manual_active = true;
  js.steering = 0.5;  // half right on the stick
  js.throttle = 0.5;
  const auto& m = rig.tick(op);
  CHECK(m.manual);
  CHECK(m.command.type == actuation::DrivingType::kLaneChanging);
  // + = right on the stick is a negative (rightward) steering angle: servo 90 − 0.5·30.
  CHECK(m.command.steering_servo_deg == Approx(75.0));
  CHECK(m.command.speed_mps == Approx(0.15));  // half of type 1's 0.3 m/s
  // Manual driving continues without position fixes (driving by hand, no GPS).
  const auto& no_fix = rig.tick(op, false);
  CHECK(no_fix.manual);
  CHECK_FALSE(no_fix.actuator.neutral);
  // Release the deadman, press e-stop: neutral, and no automatic re-engage.
  js.manual_active = false;
  js.estop_presses = 1;
  const auto& stop = rig.tick(op);
  CHECK_FALSE(stop.engaged);
  CHECK(stop.actuator.neutral);
  for (int i = 0; i < 30; ++i) {
    CHECK_FALSE(rig.tick(op).engaged);
  }
  // An explicit ENGAGE (joystick edge) resumes.
  js.engage_presses = 1;
  CHECK(rig.tick(op).engaged);
  // The lane-change button's press edge is a request (one tick).
  js.change_left_presses = 1;
  const auto& change = rig.tick(op);
  CHECK(change.request == safety::Request::kChangeLeft);
  CHECK(change.manoeuvre.phase == safety::Phase::kChangeLane);
  CHECK(rig.tick(op).request == safety::Request::kNone);
}

TEST_CASE("an operator lane-change request is passed to the manoeuvre only while engaged",
          "[daemon][controller]") {
  Rig rig;
  control::OperatorInput left;
  left.request = safety::Request::kChangeLeft;
  const auto& early = rig.tick(left);
  CHECK_FALSE(early.engaged);
  CHECK(early.request == safety::Request::kNone);
  CHECK(early.manoeuvre.phase == safety::Phase::kKeepLane);
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  const auto& o = rig.tick(left);
  CHECK(o.request == safety::Request::kChangeLeft);
  CHECK(o.manoeuvre.request_outcome == safety::RequestOutcome::kAccepted);
  CHECK(o.manoeuvre.phase == safety::Phase::kChangeLane);
  CHECK(o.manoeuvre.target_lane == 1);
  // The controller now tracks lane 1's centre: x1 = Y − 0.3 = −0.3 m.
  CHECK(o.x(0) == Approx(-rig.config.lane.width_m).margin(0.01));
}

TEST_CASE("with a command timeout, a silent ground station is a fault (neutral)",
          "[daemon][controller][failsafe]") {
  Rig rig;
  rig.config.safety.command_timeout_us = 500'000;
  rig.rebuild();
  rig.heartbeat = true;
  for (int i = 0; i < 30; ++i) {
    rig.tick();
  }
  CHECK(rig.controller->output().engaged);
  CHECK(rig.controller->output().active_faults == 0);
  rig.heartbeat = false;  // the ground station goes silent
  int ticks = 0;
  while ((rig.tick().active_faults & control::fault::kCommandTimeout) == 0) {
    ++ticks;
    REQUIRE(ticks < 20);
  }
  CHECK(ticks + 1 == 7);  // the first tick more than 500 ms after the last command (7 × 83 ms)
  CHECK(rig.controller->output().actuator.neutral);
  CHECK_FALSE(rig.controller->output().engaged);
}

TEST_CASE("the joystick drives by hand without a ground station's heartbeat",
          "[daemon][controller][failsafe][joystick]") {
  // The heartbeat guards autonomy over the link; the operator holding the deadman needs none
  // (the shipped car configuration has a 2 s timeout and no station may be running). Every
  // other fault still holds the car neutral.
  Rig rig;
  rig.config.safety.command_timeout_us = 500'000;
  rig.rebuild();
  control::JoystickInput js;
  js.connected = true;
  control::OperatorInput op;
  op.joystick = &js;
  for (int i = 0; i < 20; ++i) {  // no command ever: the timeout fault is active
    rig.tick(op);
  }
  REQUIRE((rig.controller->output().active_faults & control::fault::kCommandTimeout) != 0);
  REQUIRE(rig.controller->output().actuator.neutral);
  js.manual_active = true;
  js.throttle = 0.5;
  const auto& m = rig.tick(op);
  CHECK(m.manual);
  CHECK((m.active_faults & control::fault::kCommandTimeout) != 0);
  CHECK_FALSE(m.actuator.neutral);
  CHECK(m.command.speed_mps == Approx(0.15));
  CHECK_FALSE(m.engaged);  // manual driving is not autonomy
  // An implausible fix on top is a fault that stops manual driving too.
  rig.fix_y_m = -2'147'483.648;
  const auto& absurd = rig.tick(op);
  CHECK((absurd.active_faults & control::fault::kImplausiblePosition) != 0);
  CHECK(absurd.actuator.neutral);
}

TEST_CASE("a CRC-valid absurd fix (+2147 km, -2147 km) never steers: neutral until plausible",
          "[daemon][controller][failsafe][plausibility]") {
  // Reproduces the adversarial run: fixes at x = +2147 km, y = -2147 km used to be gated for
  // 4 ticks, then the filter re-initialised there and the car re-engaged at +30° steering.
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  REQUIRE(rig.controller->output().engaged);
  const double centre_us = rig.config.pwm.actuation.steering.centre_pulse_us;
  rig.fix_x_offset_m = 2'147'483.647;
  rig.fix_y_m = -2'147'483.648;
  for (int i = 0; i < 40; ++i) {  // 3.3 s of absurd fixes
    const auto& o = rig.tick();
    INFO("tick " << i);
    REQUIRE((o.active_faults & control::fault::kImplausiblePosition) != 0);
    REQUIRE(o.actuator.neutral);
    REQUIRE_FALSE(o.engaged);
    REQUIRE(o.actuator.steering_pulse_us == Approx(centre_us));
    REQUIRE(std::abs(o.x(0)) < 1.0);  // the filter never took the absurd position
  }
  REQUIRE(rig.controller->plausibility().counters().outside_map == 40);
  // Good fixes again: the fault holds for hold_us (1 s = 12 ticks) after the last absurd fix,
  // then engage_on_start re-engages 1 s after every fault has cleared.
  rig.fix_x_offset_m = 0.0;
  rig.fix_y_m = 0.0;
  const std::int64_t last_bad_us = rig.now_us;
  while (!rig.tick().engaged) {
    REQUIRE(rig.now_us - last_bad_us < 5'000'000);
  }
  CHECK(rig.now_us - last_bad_us >=
        rig.config.safety.plausibility.hold_us + control::Controller::kAutoReengageUs);
}

TEST_CASE("a filter re-initialisation never re-engages by itself",
          "[daemon][controller][failsafe]") {
  // The car is carried 5 m down the road: the first fix there is unreachable (dropped), the
  // next ones are consistent, the filter gates them until max_consecutive_gated and then
  // re-initialises there. Only an ENGAGE may drive again, even with engage_on_start.
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  REQUIRE(rig.controller->output().engaged);
  REQUIRE(rig.config.safety.engage_on_start);
  const std::uint64_t resets = rig.controller->filter().stats().resets;
  rig.fix_x_offset_m = 5.0;
  for (int i = 0; i < 100; ++i) {
    const auto& o = rig.tick();
    REQUIRE_FALSE(o.engaged);
    REQUIRE(o.actuator.neutral);
  }
  REQUIRE(rig.controller->filter().stats().resets == resets + 1);
  REQUIRE(rig.controller->output().active_faults == 0);  // healthy again, but not engaged
  control::OperatorInput engage;
  engage.engage = true;
  CHECK(rig.tick(engage).engaged);
}

TEST_CASE("the controller never steers from an estimate beyond the road's edges",
          "[daemon][controller][failsafe][plausibility]") {
  // config/sim.yaml: two 0.3 m lanes, lane 0 centred on y = 0, so the road spans
  // [-0.15, 0.45] m; off_road_m = 0.5 makes [-0.65, 0.95] the drivable band.
  Rig rig;
  REQUIRE(rig.config.lane.count == 2);
  REQUIRE(rig.config.lane.width_m == Approx(0.3));
  const double margin = rig.config.safety.plausibility.off_road_m;
  const double y = GENERATE(0.45 + 0.5 - 0.05, 0.45 + 0.5 + 0.05, -0.15 - 0.5 - 0.05);
  CAPTURE(y);
  REQUIRE(margin == Approx(0.5));
  const bool on_road = y <= 0.95 && y >= -0.65;
  rig.fix_y_m = y;
  bool engaged = false;
  for (int i = 0; i < 40; ++i) {
    const auto& o = rig.tick();
    engaged = engaged || o.engaged;
    if (!on_road) {
      REQUIRE((o.active_faults & control::fault::kImplausiblePosition) != 0);
      REQUIRE(o.actuator.neutral);
    }
  }
  CHECK(engaged == on_road);
}

namespace {

// (‖x_N‖ / ‖x_0‖)^(1/N) of x_{k+1} = F x_k: the closed loop's growth rate measured on a
// trajectory, an estimate of ρ(F) independent of any eigenvalue routine.
template <int N>
double growth_rate(const Eigen::Matrix<double, N, N>& f, int steps) {
  Eigen::Matrix<double, N, 1> x = Eigen::Matrix<double, N, 1>::Ones();
  double log_growth = 0.0;
  for (int k = 0; k < steps; ++k) {
    x = f * x;
    const double n = x.norm();
    log_growth += std::log(n);
    x /= n;  // renormalise: no under- or overflow
  }
  return std::exp(log_growth / steps);
}

}  // namespace

TEST_CASE("a learned gain is accepted only when it stabilises the nominal model of its bin") {
  Rig rig;
  const runtime::DaemonConfig& c = rig.config;
  for (int bin = 0; bin < rig.controller->bin_count(); ++bin) {
    model::LateralParams car = c.vehicle;
    car.speed_mps = runtime::bin_design_speed(c, bin);
    const model::LateralModel m = model::zoh_lateral_model(car);
    Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
    q.diagonal() = c.control.q_diag;
    Eigen::MatrixXd r(1, 1);
    r(0, 0) = c.control.r;
    math::PolicyIterationOptions pio;
    pio.max_iterations = 200;
    const Eigen::RowVector4d k_star = math::policy_iteration(m.a, m.b, q, r, c.control.k0, pio).k;
    struct Case {
      const char* name;
      Eigen::RowVector4d k;
    };
    const Case cases[] = {
        {"K*", k_star},
        {"K0", c.control.k0},
        {"-K*", -k_star},
        {"0 (open loop)", Eigen::RowVector4d::Zero()},
        {"K* with x1's gain 20x", k_star.cwiseProduct(Eigen::RowVector4d(20, 1, 1, 1))}};
    for (const Case& cs : cases) {
      INFO("bin " << bin << ", gain " << cs.name);
      control::ScheduleGain k(1, 4);
      k = cs.k;
      const double rho = rig.controller->nominal_closed_loop_rho(bin, k);
      const Eigen::Matrix4d f = m.a - m.b * cs.k;
      const double measured = growth_rate<4>(f, 4000);
      CHECK(rho == Approx(measured).margin(5e-3));
      const bool accepted = rho <= control::Controller::kMaxClosedLoopRho;
      CHECK(accepted == (measured < control::Controller::kMaxClosedLoopRho));
    }
    CHECK(rig.controller->nominal_closed_loop_rho(bin, control::ScheduleGain(k_star)) < 0.995);
    CHECK(rig.controller->nominal_closed_loop_rho(bin, control::ScheduleGain(-k_star)) > 1.0);
  }
  // A gain of the wrong size, a bin out of range, a non-finite gain: never "stabilising".
  control::ScheduleGain nan_k(1, 4);
  nan_k << std::nan(""), 0, 0, 0;
  CHECK(std::isinf(rig.controller->nominal_closed_loop_rho(0, nan_k)));
  CHECK(std::isinf(rig.controller->nominal_closed_loop_rho(-1, control::ScheduleGain::Zero(1, 4))));
  CHECK(std::isinf(rig.controller->nominal_closed_loop_rho(0, control::ScheduleGain::Zero(1, 6))));
}

TEST_CASE("with output feedback the gate checks the z loop of eq. (25): K*·Θ has ρ(A − BK*)") {
  test::TempDir dir;
  runtime::DaemonConfig c =
      runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
  c.control.feedback = runtime::ControlConfig::Feedback::kOutput;
  c.storage.output_gains_path = dir.path() + "/gains-output.txt";
  const auto k0 = runtime::output_feedback_k0(c, 0);
  runtime::GainStore store(c.storage.output_gains_path, c.control.speed_bin_edges_mps,
                           std::vector<double>(k0.data(), k0.data() + 6));
  const control::Controller controller(runtime::control_config(c), store.schedule());
  model::LateralParams car = c.vehicle;
  const double v = runtime::bin_design_speed(c, 0);
  car.speed_mps = v;
  const model::LateralModel m = model::zoh_lateral_model(car);
  Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
  q.diagonal() = c.control.q_diag;
  Eigen::MatrixXd r(1, 1);
  r(0, 0) = c.control.r;
  math::PolicyIterationOptions pio;
  pio.max_iterations = 200;
  const Eigen::RowVector4d k_star = math::policy_iteration(m.a, m.b, q, r, c.control.k0, pio).k;
  const Eigen::MatrixXd theta = runtime::output_feedback_theta(c, v);
  control::ScheduleGain k_tilde(1, 6);
  k_tilde = k_star * theta;
  const Eigen::Matrix4d f = m.a - m.b * k_star;
  // The two extra modes of the z loop are 0, so its ρ is that of the state closed loop.
  CHECK(controller.nominal_closed_loop_rho(0, k_tilde) ==
        Approx(growth_rate<4>(f, 4000)).margin(5e-3));
  CHECK(controller.nominal_closed_loop_rho(0, k_tilde) < 0.995);
  control::ScheduleGain flipped(1, 6);
  flipped = -k_tilde;
  CHECK(controller.nominal_closed_loop_rho(0, flipped) > 1.0);
}

namespace {

// K* of bin 0's nominal model (Algorithm 1): a gain that passes the model checks.
Eigen::RowVector4d bin0_k_star(const runtime::DaemonConfig& c) {
  return test::model_k_star(c.vehicle, runtime::bin_design_speed(c, 0), c.control.q_diag,
                            c.control.r, c.control.k0);
}

// The helper's answer for bin 0's first window when the identification is right: K* and the
// car's own model at the bin's design speed.
control::WindowResult accepted_window(const runtime::DaemonConfig& c) {
  control::WindowResult r;
  r.bin = 0;
  r.attempt = 1;
  r.ok = true;
  r.k = bin0_k_star(c);
  r.reason = "accepted";
  model::LateralParams car = c.vehicle;
  car.speed_mps = runtime::bin_design_speed(c, 0);
  car.sample_time_s = c.control.sample_time_s;
  const model::LateralModel m = model::zoh_lateral_model(car);
  r.model_valid = true;
  r.a_id = m.a;
  r.b_id = m.b;
  r.model_speed_mps = car.speed_mps;
  return r;
}

// Drives the rig until bin 0's window is complete, then hands it the helper's answer K*: the
// tick that starts the trial.
control::ControllerOutput start_trial(Rig& rig, const control::WindowResult& result) {
  rig.config.sim->learning_state = runtime::SimConfig::LearningState::kEstimate;  // the window
  rig.rebuild();
  REQUIRE(runtime::control_config(rig.config).control.learn_from ==
          runtime::ControlConfig::LearnFrom::kWindow);
  int ticks = 0;
  while (!rig.tick().window_ready) {
    REQUIRE(++ticks < 400);
  }
  rig.window_result = &result;
  const control::ControllerOutput started = rig.tick();
  rig.window_result = nullptr;
  return started;
}

}  // namespace

TEST_CASE("a learned gain drives lane keeping on trial and is accepted after its full length",
          "[daemon][controller][trial]") {
  Rig rig;
  const control::WindowResult r = accepted_window(rig.config);
  const control::ControllerOutput started = start_trial(rig, r);
  REQUIRE(started.learning_event);
  REQUIRE(started.trial_started);
  CHECK_FALSE(started.gain_accepted);
  CHECK(rig.controller->has_model(0));  // the observer drives with it from the trial on
  CHECK_FALSE(rig.gains->schedule().is_learned(0));
  const int n = static_cast<int>(
      std::ceil(rig.config.control.trial.duration_s / rig.config.control.sample_time_s));
  for (int i = 1; i <= n; ++i) {
    INFO("trial tick " << i);
    const control::ControllerOutput& o = rig.tick();
    REQUIRE(o.speed_bin == 0);
    if (i < n) {
      REQUIRE(o.on_trial);
      REQUIRE_FALSE(o.learning_event);
      CHECK(o.k.isApprox(r.k));  // the trial gain drives
      CHECK(o.exploration_rad == 0.0);
    } else {
      REQUIRE(o.learning_event);
      CHECK(o.trial_ended);
      CHECK(o.gain_accepted);
      CHECK(o.k.isApprox(r.k));  // now the installed gain
    }
  }
  CHECK(rig.controller->bin_status(0).phase == control::LearnPhase::kApplied);
  CHECK(rig.controller->has_model(0));
}

TEST_CASE("a trial breach reverts to the previous gain on the very tick it is seen",
          "[daemon][controller][trial]") {
  Rig rig;
  const control::WindowResult r = accepted_window(rig.config);
  REQUIRE(start_trial(rig, r).trial_started);
  REQUIRE(rig.controller->has_model(0));
  // The car drifts off the lane centre by 1 cm per tick (within the plausibility limits): its
  // measured cost, heading (0.12 m/s sideways at 0.3 m/s) or offset leaves the trial's bounds
  // within a few ticks.
  const double bound = rig.config.control.trial.max_offset_m;
  const double heading_bound = rig.config.control.trial.max_heading_rad;
  bool breached = false;
  for (int i = 0; i < 40 && !breached; ++i) {
    rig.fix_y_m += 0.01;
    const control::ControllerOutput& o = rig.tick();
    REQUIRE(o.engaged);
    if (o.learning_event) {
      breached = true;
      CHECK(o.trial_ended);
      CHECK_FALSE(o.gain_accepted);
      CHECK_FALSE(o.on_trial);
      const control::BinStatus& b = rig.controller->bin_status(0);
      INFO(b.message);
      const std::string why(b.message);
      CHECK(b.trial_breached);
      if (why.find("(heading)") != std::string::npos) {
        CHECK(std::abs(o.x(2)) > heading_bound);
      } else if (why.find("(lateral offset)") != std::string::npos) {
        CHECK(std::abs(o.x(0)) > bound);
      } else {  // the stage costs of the drift exceed 3x the collection's (K0 and exploration)
        CHECK(why.find("(cost): measured cost") != std::string::npos);
      }
      // This very tick is driven by the previous gain (K0: nothing is learned).
      CHECK(o.k.isApprox(control::ScheduleGain(rig.config.control.k0)));
      CHECK(o.u_feedback_rad == Approx(-(rig.config.control.k0 * o.x)(0, 0)));
    } else {
      REQUIRE(o.on_trial);
      CHECK(std::abs(o.x(0)) <= bound);
      CHECK(std::abs(o.x(2)) <= heading_bound);
      CHECK(o.k.isApprox(r.k));
    }
  }
  REQUIRE(breached);
  CHECK_FALSE(rig.gains->schedule().is_learned(0));
  CHECK(rig.controller->bin_status(0).attempts == 1);
  CHECK_FALSE(rig.controller->has_model(0));  // reverted with its gain: x2 kinematic again
}
