// Joystick mapping and deadman (pure), and the Linux js backend against a fake device: js_event
// structs written into a FIFO at the device path (unplug = writer closes and the node vanishes).
#include <fcntl.h>
#include <linux/joystick.h>
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <cstdlib>
#include <string>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/hal/joystick.hpp"
#include "adpilot/hal/linux/joystick_device.hpp"

using adpilot::hal::JoystickEvent;
using adpilot::hal::JoystickMapper;
using adpilot::hal::JoystickMapping;
using adpilot::hal::linux_::JoystickDevice;
using adpilot::hal::linux_::JoystickDeviceConfig;

namespace {

JoystickEvent axis(int n, int v, bool init = false) {
  JoystickEvent e;
  e.kind = JoystickEvent::Kind::kAxis;
  e.number = static_cast<std::uint8_t>(n);
  e.value = static_cast<std::int16_t>(v);
  e.initial = init;
  return e;
}
JoystickEvent button(int n, bool pressed, bool init = false) {
  JoystickEvent e;
  e.kind = JoystickEvent::Kind::kButton;
  e.number = static_cast<std::uint8_t>(n);
  e.value = pressed ? 1 : 0;
  e.initial = init;
  return e;
}

// A fake js device: a FIFO created under a temporary name and renamed into place with the
// writer already open, so the reader never sees a FIFO without a writer.
struct FakeJoystick {
  std::string dir, path;
  int writer = -1;
  FakeJoystick() {
    char tmpl[] = "/tmp/adpilot-joy-XXXXXX";
    REQUIRE(::mkdtemp(tmpl) != nullptr);
    dir = tmpl;
    path = dir + "/js0";
    plug();
  }
  ~FakeJoystick() {
    unplug();
    ::rmdir(dir.c_str());
  }
  void plug() {
    const std::string tmp = dir + "/js0.tmp";
    REQUIRE(::mkfifo(tmp.c_str(), 0600) == 0);
    writer = ::open(tmp.c_str(), O_RDWR | O_NONBLOCK);
    REQUIRE(writer >= 0);
    REQUIRE(::rename(tmp.c_str(), path.c_str()) == 0);
  }
  void unplug() {
    if (writer >= 0) {
      ::close(writer);
      writer = -1;
      ::unlink(path.c_str());
    }
  }
  void send(std::uint8_t type, std::uint8_t number, std::int16_t value) const {
    js_event e{};
    e.time = 0;
    e.type = type;
    e.number = number;
    e.value = value;
    REQUIRE(::write(writer, &e, sizeof e) == static_cast<ssize_t>(sizeof e));
  }
};

JoystickDeviceConfig fake_config(const std::string& path) {
  JoystickDeviceConfig c;
  c.device_path = path;
  c.reopen_backoff_initial_ms = 1;
  c.reopen_backoff_max_ms = 4;
  return c;
}

}  // namespace

TEST_CASE("axis normalisation: dead zone, rescaling, inversion, limits", "[hal][joystick]") {
  CHECK(JoystickMapper::normalise_axis(0, 0.1, false) == 0.0);
  CHECK(JoystickMapper::normalise_axis(3000, 0.1, false) == 0.0);  // 0.0916 < 0.1
  CHECK(JoystickMapper::normalise_axis(32767, 0.1, false) == Approx(1.0));
  CHECK(JoystickMapper::normalise_axis(-32768, 0.1, false) == Approx(-1.0));
  CHECK(JoystickMapper::normalise_axis(32767, 0.1, true) == Approx(-1.0));
  // Halfway between the dead-zone edge and full scale maps to 0.5.
  const auto mid = static_cast<std::int16_t>(std::lround(32767 * 0.55));
  CHECK(JoystickMapper::normalise_axis(mid, 0.1, false) == Approx(0.5).margin(1e-4));
}

TEST_CASE("mapping validation names the problem", "[hal][joystick]") {
  JoystickMapping m;
  CHECK(m.validate().empty());
  m.reverse_button = m.manual_button;
  CHECK_THAT(m.validate(), Catch::Matchers::Contains("must all differ"));
  m = JoystickMapping{};
  m.throttle_axis = m.steering_axis;
  CHECK_FALSE(m.validate().empty());
  m = JoystickMapping{};
  m.deadzone = 0.7;
  CHECK_THAT(m.validate(), Catch::Matchers::Contains("deadzone"));
}

TEST_CASE("deadman: commands only while the manual button is held after a fresh press",
          "[hal][joystick]") {
  JoystickMapping m;
  JoystickMapper mapper(m);
  mapper.on_connect();
  // Initial-state events report the button held: this must not engage.
  mapper.apply(button(m.manual_button, true, /*init=*/true), 1);
  mapper.apply(axis(m.steering_axis, 32767), 2);
  CHECK(mapper.state().manual_held);
  CHECK_FALSE(mapper.state().manual_active);
  CHECK(mapper.state().steering == 0.0);
  CHECK(mapper.state().steering_axis == Approx(1.0));
  // Release and press again: engaged.
  mapper.apply(button(m.manual_button, false), 3);
  mapper.apply(button(m.manual_button, true), 4);
  CHECK(mapper.state().manual_active);
  CHECK(mapper.state().steering == Approx(1.0));
  mapper.apply(axis(m.throttle_axis, -32767), 5);  // stick up (inverted): forward
  CHECK(mapper.state().throttle == Approx(1.0));
  mapper.apply(button(m.reverse_button, true), 6);
  CHECK(mapper.state().throttle == Approx(-1.0));
  mapper.apply(button(m.reverse_button, false), 6);
  // Releasing the deadman stops commands at once.
  mapper.apply(button(m.manual_button, false), 7);
  CHECK_FALSE(mapper.state().manual_active);
  CHECK(mapper.state().steering == 0.0);
  CHECK(mapper.state().throttle == 0.0);
  // Pressing with the throttle open is refused.
  mapper.apply(button(m.manual_button, true), 8);
  CHECK_FALSE(mapper.state().manual_active);
  CHECK(mapper.state().engage_refused == 1);
  CHECK(mapper.state().manual_presses == 2);
}

TEST_CASE("e-stop blocks manual commands and needs a new deadman press", "[hal][joystick]") {
  JoystickMapping m;
  JoystickMapper mapper(m);
  mapper.on_connect();
  mapper.apply(button(m.manual_button, true), 1);
  mapper.apply(axis(m.steering_axis, -32767), 2);
  REQUIRE(mapper.state().manual_active);
  mapper.apply(button(m.estop_button, true), 3);
  CHECK_FALSE(mapper.state().manual_active);
  CHECK(mapper.state().steering == 0.0);
  CHECK(mapper.state().estop_presses == 1);
  mapper.apply(button(m.estop_button, false), 4);
  CHECK_FALSE(mapper.state().manual_active);  // still held deadman does not re-engage
  mapper.apply(button(m.engage_autonomous_button, true), 5);
  mapper.apply(button(m.engage_autonomous_button, false), 6);
  CHECK(mapper.state().engage_presses == 1);
}

TEST_CASE("disconnect stops manual commands, mapping does not allocate", "[hal][joystick][rt]") {
  JoystickMapping m;
  JoystickMapper mapper(m);
  mapper.on_connect();
  adpilot::alloc::AllocationCounter guard;
  mapper.apply(button(m.manual_button, true), 1);
  mapper.apply(axis(m.steering_axis, 20000), 2);
  REQUIRE(mapper.state().manual_active);
  mapper.on_disconnect();
  CHECK(guard.count() == 0);
  CHECK_FALSE(mapper.state().connected);
  CHECK_FALSE(mapper.state().manual_active);
  CHECK(mapper.state().steering == 0.0);
  CHECK(mapper.state().disconnects == 1);
}

TEST_CASE("js backend reads events from a fake device and survives unplug and replug",
          "[hal][joystick]") {
  FakeJoystick fake;
  JoystickDevice joy(fake_config(fake.path));
  const auto& m = JoystickMapping{};
  REQUIRE(joy.is_open());
  CHECK(joy.poll(0).connected);

  fake.send(JS_EVENT_BUTTON | JS_EVENT_INIT, static_cast<std::uint8_t>(m.manual_button), 0);
  fake.send(JS_EVENT_BUTTON, static_cast<std::uint8_t>(m.manual_button), 1);
  fake.send(JS_EVENT_AXIS, static_cast<std::uint8_t>(m.steering_axis), 32767);
  auto s = joy.poll(100);
  CHECK(s.events == 3);
  CHECK(s.manual_active);
  CHECK(s.steering == Approx(1.0));

  // A record split across writes is reassembled.
  js_event e{};
  e.type = JS_EVENT_AXIS;
  e.number = static_cast<std::uint8_t>(m.steering_axis);
  e.value = -32767;
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(&e);
  REQUIRE(::write(fake.writer, bytes, 3) == 3);
  s = joy.poll(100);
  CHECK(s.steering == Approx(1.0));
  REQUIRE(::write(fake.writer, bytes + 3, sizeof e - 3) == static_cast<ssize_t>(sizeof e - 3));
  s = joy.poll(100);
  CHECK(s.steering == Approx(-1.0));

  // Unplug: commands stop at once.
  fake.unplug();
  s = joy.poll(100);
  CHECK_FALSE(s.connected);
  CHECK_FALSE(s.manual_active);
  CHECK(s.steering == 0.0);
  CHECK(s.disconnects == 1);
  for (int i = 0; i < 5; ++i) {
    joy.poll(5);
  }
  CHECK_FALSE(joy.is_open());
  CHECK(joy.last_errno() == ENOENT);

  // Replug: the init event says the deadman is held, which must not re-engage.
  fake.plug();
  fake.send(JS_EVENT_BUTTON | JS_EVENT_INIT, static_cast<std::uint8_t>(m.manual_button), 1);
  for (int i = 0; i < 200 && !joy.state().connected; ++i) {
    joy.poll(5);
  }
  REQUIRE(joy.state().connected);
  s = joy.poll(50);
  CHECK(s.manual_held);
  CHECK_FALSE(s.manual_active);
  CHECK(joy.reopen_attempts() >= 1);
}

TEST_CASE("joystick open errors are clear", "[hal][joystick]") {
  auto c = fake_config("/dev/input/js-does-not-exist");
  CHECK_THROWS_WITH(JoystickDevice(c), Catch::Matchers::Contains("no joystick at"));
  c.require_present = false;
  JoystickDevice waiting(c);  // hot-plug: starts disconnected
  CHECK_FALSE(waiting.poll(0).connected);
  CHECK_THAT(adpilot::hal::linux_::describe_joystick_open_error("/dev/input/js0", EACCES),
             Catch::Matchers::Contains("usermod -aG"));
  c = fake_config("/dev/null");  // a character device that is not a joystick
  CHECK_THROWS_WITH(JoystickDevice(c), Catch::Matchers::Contains("not a js joystick device"));
  c.mapping.estop_button = c.mapping.manual_button;
  CHECK_THROWS_AS(JoystickDevice(c), std::invalid_argument);
}
