// The raw learning window's recorder: fixed capacity (overflow counted, never stored), start
// clears, the newest u is replaced by the applied value, copies only between equal capacities.
#include <catch2/catch.hpp>

#include "adpilot/control/window_recorder.hpp"

using adpilot::control::WindowRecorder;

TEST_CASE("the recorder keeps what fits, counts the rest, and starts empty") {
  WindowRecorder w(3, 2, 4);
  CHECK_FALSE(w.active());
  w.start(1, 0.3, 1000);
  CHECK(w.active());
  CHECK(w.bin() == 1);
  CHECK(w.lane_centre_y_m() == 0.3);
  CHECK(w.start_us() == 1000);
  for (int i = 0; i < 5; ++i) {
    w.add_steering(1000 + 83'000 * i, 0.01 * i);
    w.add_speed(1000 + 83'000 * i, 0.3);
  }
  w.add_offset(2000, 0.01);
  w.add_offset(3000, 0.02);
  w.add_offset(4000, 0.03);  // beyond the 2 fixes of room
  w.add_yaw_rate(2500, -0.1);
  CHECK(w.u().size() == 3);
  CHECK(w.v().size() == 3);
  CHECK(w.y().size() == 2);
  CHECK(w.r().size() == 1);
  CHECK(w.dropped() == 2 + 2 + 1);
  CHECK(w.u()[2].utime_us == 1000 + 83'000 * 2);
  CHECK(w.u()[2].value == 0.02);
  w.set_last_steering(-0.5);
  CHECK(w.u()[2].value == -0.5);
  CHECK(w.y()[1].value == 0.02);
  w.stop();
  CHECK_FALSE(w.active());
  CHECK(w.u().size() == 3);  // stopping keeps the data for the hand-over
  w.start(0, 0.0, 9000);
  CHECK(w.u().size() == 0);
  CHECK(w.y().size() == 0);
  CHECK(w.dropped() == 0);
}

TEST_CASE("a copy needs the same capacity and carries every sample") {
  WindowRecorder a(4, 4, 4), b(4, 4, 4), small(3, 4, 4);
  a.start(2, -0.3, 5);
  a.add_steering(10, 0.1);
  a.add_offset(11, 0.2);
  a.add_yaw_rate(12, 0.3);
  a.add_speed(10, 0.4);
  REQUIRE(b.copy_from(a));
  CHECK(b.bin() == 2);
  CHECK(b.start_us() == 5);
  CHECK(b.lane_centre_y_m() == -0.3);
  REQUIRE(b.u().size() == 1);
  CHECK(b.u()[0].value == 0.1);
  CHECK(b.y()[0].utime_us == 11);
  CHECK(b.r()[0].value == 0.3);
  CHECK(b.v()[0].value == 0.4);
  CHECK_FALSE(small.copy_from(a));
  CHECK(small.u().size() == 0);
}

TEST_CASE("the window's capacity covers its ticks, 50 Hz fixes and 400 Hz gyro samples") {
  const WindowRecorder w = WindowRecorder::for_window(100, 0.083);
  CHECK(w.u().capacity() == 108);
  CHECK(w.v().capacity() == 108);
  CHECK(w.y().capacity() >= static_cast<std::size_t>(108 * 0.083 * 50));
  CHECK(w.r().capacity() >= static_cast<std::size_t>(108 * 0.083 * 400));
  const WindowRecorder fast = WindowRecorder::for_window(10, 0.001);  // at least 4 per tick
  CHECK(fast.y().capacity() == 18 * 4);
  CHECK(fast.r().capacity() == 18 * 4);
}
