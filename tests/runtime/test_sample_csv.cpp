// Strict CSV reading: every error names file, line and column.
#include <catch2/catch.hpp>

#include "adpilot/runtime/sample_csv.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot::runtime;
using adpilot::test::TempDir;
using Catch::Matchers::Contains;

TEST_CASE("A well-formed sample file gives one transition per consecutive pair") {
  TempDir dir;
  const auto path = dir.write("s.csv",
                              "k,x1,x2,u1,episode\n"
                              "0,1,2,0.5,0\n"
                              "1,3,4,0.6,0\n"
                              "2,5,6,0.7,0\n"
                              "0,9,9,0.1,1\n"
                              "1,8,8,0.2,1\n"
                              "3,7,7,0.3,1\n");
  const auto s = state_samples_from_csv(read_numeric_csv(path), path);
  CHECK(s.n == 2);
  CHECK(s.m == 1);
  CHECK(s.rows == 6);
  CHECK(s.episodes == 2);
  CHECK(s.gaps == 1);  // k 1 → 3 in episode 1
  REQUIRE(s.transitions.size() == 3);
  CHECK(s.transitions[1].x == std::vector<double>{3, 4});
  CHECK(s.transitions[1].u == std::vector<double>{0.6});
  CHECK(s.transitions[1].x_next == std::vector<double>{5, 6});
  CHECK(s.transitions[2].x == std::vector<double>{9, 9});  // never across episodes
}

TEST_CASE("Malformed CSV errors name the line and column") {
  TempDir dir;
  auto error_of = [&](const std::string& text) {
    const auto path = dir.write("bad.csv", text);
    try {
      state_samples_from_csv(read_numeric_csv(path), path);
    } catch (const CsvError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK_THAT(error_of("k,x1,u1\n0,1,2\n1,abc,3\n"), Contains("bad.csv:3:2:") && Contains("abc"));
  CHECK_THAT(error_of("k,x1,u1\n0,1,2\n1,nan,3\n"), Contains(":3:2:"));
  CHECK_THAT(error_of("k,x1,u1\n0,1,2\n1,inf,3\n"), Contains(":3:2:"));
  CHECK_THAT(error_of("k,x1,u1\n0,1,2\n1,2\n"), Contains(":3:3:") && Contains("expected 3"));
  CHECK_THAT(error_of("k,x1,u1\n0,1,2,4\n"), Contains(":2:4:"));
  CHECK_THAT(error_of(""), Contains("empty"));
  CHECK_THAT(error_of("k,x1,x1,u1\n"), Contains("duplicate"));
  CHECK_THAT(error_of("x1,u1\n1,2\n"), Contains("missing column 'k'"));
  CHECK_THAT(error_of("k,x1\n1,2\n"), Contains("u1..um"));
  CHECK_THAT(error_of("k,x1,u1,speed\n1,2,3,4\n"), Contains("unexpected column 'speed'"));
}

TEST_CASE("A missing file is reported by name") {
  CHECK_THROWS_WITH(read_numeric_csv("/nonexistent/dir/s.csv"), Contains("/nonexistent/dir/s.csv"));
}
