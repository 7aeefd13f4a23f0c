// The daemon's functional core with synthetic inputs: engagement and faults, the joystick's
// manual override and e-stop, and operator requests, without any device or simulator.
#include <catch2/catch.hpp>

#include "adpilot/runtime/controller.hpp"
#include "support/temp_dir.hpp"

namespace {

using namespace adpilot;

struct Rig {
  test::TempDir dir;
  runtime::DaemonConfig config;
  std::unique_ptr<runtime::GainStore> gains;
  std::unique_ptr<runtime::Controller> controller;
  safety::NeighbourTable neighbours;
  std::int64_t now_us = 1'000'000;
  double x_m = 0.0;
  bool heartbeat = false;  // an operator command arrives with every tick
  std::int64_t last_command_us = 0;

  Rig() {
    config = runtime::load_daemon_config(std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml");
    config.storage.gains_path = dir.path() + "/gains.txt";
    gains = std::make_unique<runtime::GainStore>(
        config.storage.gains_path, config.control.speed_bin_edges_mps,
        std::vector<double>(config.control.k0.data(), config.control.k0.data() + 4));
    controller = std::make_unique<runtime::Controller>(config, *gains);
  }

  // One tick of 83 ms: a fix on the lane-0 centre line (car driving straight at 0.3 m/s) unless
  // `fix` is false, then the controller.
  const runtime::ControllerOutput& tick(runtime::OperatorInput op = {}, bool fix = true) {
    now_us += 83'000;
    x_m += 0.3 * 0.083;
    if (fix) {
      estimation::PositionFix f;
      f.utime_us = now_us;
      f.x_m = x_m;
      f.y_m = 0.0;
      f.valid = true;
      controller->add_fix(f);
    }
    neighbours.list_utime_us = now_us;  // a fresh, empty list: no constraint
    runtime::ControllerInput in;
    in.now_us = now_us;
    in.now_epoch_us = now_us;
    in.dt_s = 0.083;
    in.neighbours = &neighbours;
    in.op = op;
    if (heartbeat) {
      last_command_us = now_us;
    }
    in.last_command_epoch_us = last_command_us;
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
  while (!(rig.tick({}, false).active_faults & runtime::fault::kPositionStale)) {
    ++t;
    REQUIRE(t < 10);
  }
  CHECK(t + 1 <= 4);
  const auto& o = rig.controller->output();
  CHECK(o.actuator.neutral);
  CHECK_FALSE(o.engaged);
  CHECK((o.new_faults & runtime::fault::kPositionStale) != 0);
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
  runtime::ControllerInput in;
  rig.now_us += 83'000;
  in.now_us = rig.now_us;
  in.now_epoch_us = rig.now_us;
  in.neighbours = &rig.neighbours;
  in.shell_faults = runtime::fault::kI2c;
  const auto& o = rig.controller->tick(in);
  CHECK(o.actuator.neutral);
  CHECK(o.actuator.throttle_pulse_us == rig.config.pwm.actuation.esc.neutral_pulse_us);
  CHECK(o.actuator.steering_pulse_us == rig.config.pwm.actuation.steering.centre_pulse_us);
  CHECK((o.active_faults & runtime::fault::kI2c) != 0);
}

TEST_CASE("the joystick's deadman overrides autonomy; its e-stop disengages",
          "[daemon][controller][joystick]") {
  Rig rig;
  for (int i = 0; i < 20; ++i) {
    rig.tick();
  }
  hal::JoystickState js;
  js.connected = true;
  runtime::OperatorInput op;
  op.joystick = &js;
  rig.tick(op);  // the controller sees the pad once before edges count
  js.manual_active = true;
  js.manual_held = true;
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
  js.manual_held = false;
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
  runtime::OperatorInput left;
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
  rig.controller = std::make_unique<runtime::Controller>(rig.config, *rig.gains);
  rig.heartbeat = true;
  for (int i = 0; i < 30; ++i) {
    rig.tick();
  }
  CHECK(rig.controller->output().engaged);
  CHECK(rig.controller->output().active_faults == 0);
  rig.heartbeat = false;  // the ground station goes silent
  int ticks = 0;
  while ((rig.tick().active_faults & runtime::fault::kCommandTimeout) == 0) {
    ++ticks;
    REQUIRE(ticks < 20);
  }
  CHECK(ticks + 1 == 7);  // the first tick more than 500 ms after the last command (7 × 83 ms)
  CHECK(rig.controller->output().actuator.neutral);
  CHECK_FALSE(rig.controller->output().engaged);
}
