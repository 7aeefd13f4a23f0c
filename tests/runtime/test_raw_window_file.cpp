// Raw learning windows through files (runtime/raw_window_file.hpp): the file half of the CSV
// module whose text half tests/ident/test_raw_window.cpp checks.
#include <catch2/catch.hpp>
#include <fstream>
#include <string>

#include "adpilot/ident/raw_window.hpp"
#include "adpilot/runtime/raw_window_file.hpp"
#include "support/temp_dir.hpp"

using adpilot::ident::RawWindow;
using adpilot::ident::RawWindowError;

TEST_CASE("A raw window survives a file round trip exactly") {
  RawWindow w;
  w.metadata.emplace_back("vehicle", "bench");
  // Values with 17 significant digits, at shared and distinct times.
  w.u = {{0.0, 0.1}, {0.1, -0.123456789012345678}};
  w.y = {{0.0, 0.25}, {0.0625, 0.2500000000000001}};
  w.r = {{0.01, 1e-3}};
  w.v = {{0.0, 0.3}};
  adpilot::test::TempDir dir;
  const std::string path = dir.path() + "/window.csv";
  adpilot::runtime::write_raw_window_file(w, path);
  std::ifstream in(path, std::ios::binary);
  const std::string on_disk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(on_disk == adpilot::ident::format_raw_window(w));
  adpilot::ident::RawWindowReadOptions options;
  options.min_fixes = 1;
  const RawWindow back = adpilot::runtime::read_raw_window_file(path, options);
  REQUIRE(back.u.size() == 2);
  CHECK(back.u[1].t == w.u[1].t);
  CHECK(back.u[1].value == w.u[1].value);
  REQUIRE(back.y.size() == 2);
  CHECK(back.y[1].value == w.y[1].value);
  REQUIRE(back.r.size() == 1);
  CHECK(back.r[0].t == w.r[0].t);
  CHECK(back.metadata == w.metadata);
}

TEST_CASE("An unreadable raw window file is refused with its name") {
  try {
    adpilot::runtime::read_raw_window_file("/nonexistent/dir/w.csv");
    FAIL("no error");
  } catch (const RawWindowError& e) {
    CHECK(std::string(e.what()).find("/nonexistent/dir/w.csv") != std::string::npos);
  }
  CHECK_THROWS_AS(adpilot::runtime::write_raw_window_file(RawWindow{}, "/nonexistent/dir/w.csv"),
                  std::runtime_error);
}

TEST_CASE("A recorded window becomes the file's series: seconds from its start, sorted") {
  adpilot::control::WindowRecorder rec(4, 4, 4);
  rec.start(0, 0.0, 1'000'000);
  rec.add_steering(1'000'000, 0.1);
  rec.add_steering(1'083'000, 0.2);
  rec.add_offset(1'050'000, 0.02);
  rec.add_offset(1'020'000, 0.01);  // a late fix, replayed by the filter: arrives second
  rec.add_yaw_rate(1'010'000, -0.5);
  rec.add_speed(1'000'000, 0.3);
  const RawWindow w = adpilot::runtime::to_raw_window(rec, {{"speed_bin", "0"}});
  REQUIRE(w.metadata.size() == 1);
  REQUIRE(w.u.size() == 2);
  CHECK(w.u[0].t == 0.0);
  CHECK(w.u[1].t == Approx(0.083).margin(1e-12));
  CHECK(w.u[1].value == 0.2);
  REQUIRE(w.y.size() == 2);
  CHECK(w.y[0].t == Approx(0.02).margin(1e-12));
  CHECK(w.y[0].value == 0.01);
  CHECK(w.y[1].value == 0.02);
  CHECK(w.r[0].t == Approx(0.01).margin(1e-12));
  CHECK(w.v[0].value == 0.3);
  // The text parses back (the same checks `adpilot learn --raw` applies; no fix minimum here).
  adpilot::ident::RawWindowReadOptions o;
  o.min_fixes = 1;
  const RawWindow back =
      adpilot::ident::parse_raw_window(adpilot::ident::format_raw_window(w), "recorded.csv", o);
  CHECK(back.y.size() == 2);
  CHECK(back.u.size() == 2);
}
