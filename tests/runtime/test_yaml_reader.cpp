// The YAML reader refuses what yaml-cpp accepts silently: a key or section written twice (yaml-cpp
// keeps both pairs and a lookup returns one of them, so the other value would be ignored), keys
// that are not strings, self-referring aliases and alias bombs. Lines in the expected messages are
// counted from the test's own text, independently of yaml-cpp's marks.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>

#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/yaml_reader.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot;
using Catch::Matchers::Contains;

namespace {

// 1-based line of the n-th (0-based) occurrence of `needle` at the start of a line.
int nth_line_of(const std::string& text, const std::string& needle, int nth = 0) {
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.rfind(needle, 0) == 0 && nth-- == 0) {
      return number;
    }
  }
  FAIL("'" << needle << "' not found");
  return 0;
}

std::string loader_error(const std::string& path) {
  try {
    runtime::load_daemon_config(path);
  } catch (const runtime::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

std::string reader_error(const std::string& path) {
  try {
    const runtime::YamlReader y(path);
  } catch (const runtime::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

std::string reader_error_within_5_s(const std::string& path) {
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(fds[0]);
    ::alarm(5);  // default action: the child ends, and the parent sees SIGALRM
    const std::string e = reader_error(path);
    const bool ok = ::write(fds[1], e.data(), e.size()) == static_cast<ssize_t>(e.size());
    ::_exit(ok ? 0 : 1);
  }
  ::close(fds[1]);
  std::string out;
  char buf[512];
  ssize_t n = 0;
  while ((n = ::read(fds[0], buf, sizeof buf)) > 0) {  // EOF when the child exits
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  if (WIFSIGNALED(status)) {
    FAIL("YamlReader blocked on " << path << " (child ended by signal " << WTERMSIG(status) << ")");
  }
  return out;
}

std::string insert_after(std::string text, const std::string& line_start, const std::string& add) {
  const std::size_t at = text.find("\n" + line_start);
  REQUIRE(at != std::string::npos);
  const std::size_t end = text.find('\n', at + 1);
  return text.insert(end + 1, add);
}

}  // namespace

TEST_CASE("A key written twice in a section is refused, naming both lines") {
  test::TempDir dir;
  // The second mass would be ignored by yaml-cpp (a lookup finds the first): refuse it.
  const std::string text =
      insert_after(adpilot::test::read_file(adpilot::test::config_dir() + "/adpilot.yaml"),
                   "  mass_kg: 3.0", "  mass_kg: 30.0\n");
  const std::string path = dir.write("dup.yaml", text);
  const int first = nth_line_of(text, "  mass_kg: 3.0");
  const int second = nth_line_of(text, "  mass_kg: 30.0");
  REQUIRE(second == first + 1);
  CHECK(loader_error(path) == path + ":" + std::to_string(second) +
                                  ": vehicle.mass_kg: key 'mass_kg' duplicates line " +
                                  std::to_string(first));
}

TEST_CASE("A section written twice is refused, naming both lines") {
  test::TempDir dir;
  const std::string original =
      adpilot::test::read_file(adpilot::test::config_dir() + "/adpilot.yaml");
  const std::string text = original + "lane:\n  width_m: 0.6\n";
  const std::string path = dir.write("dup.yaml", text);
  CHECK(loader_error(path) == path + ":" + std::to_string(nth_line_of(text, "lane:", 1)) +
                                  ": lane: key 'lane' duplicates line " +
                                  std::to_string(nth_line_of(text, "lane:")));
  // The unchanged file still loads: the check does not refuse good files.
  CHECK(loader_error(dir.write("good.yaml", original)) == "no error");
  CHECK(loader_error(adpilot::test::config_dir() + "/sim.yaml") == "no error");
}

TEST_CASE("Duplicates are found in every mapping: flow style, quoted keys, list items") {
  test::TempDir dir;
  struct Case {
    const char* name;
    const char* text;
    const char* message;  // after "FILE:"
  };
  const Case cases[] = {
      {"flow mapping", "a: {k: 1, k: 2}\n", "1: a.k: key 'k' duplicates line 1"},
      {"quoted and plain spelling", "a:\n  \"k\": 1\n  k: 2\n",
       "3: a.k: key 'k' duplicates line 2"},
      {"mapping in a list", "a:\n  - x: 1\n    y: 2\n    x: 3\n",
       "4: a[0].x: key 'x' duplicates line 2"},
      {"second list item", "a:\n  - x: 1\n  - x: 2\n    x: 4\n",
       "4: a[1].x: key 'x' duplicates line 3"},
      {"top level", "a: 1\nb: 2\na: 3\n", "3: a: key 'a' duplicates line 1"},
  };
  for (const Case& c : cases) {
    SECTION(c.name) {
      const std::string path = dir.write("t.yaml", c.text);
      CHECK(reader_error(path) == path + ":" + c.message);
    }
  }
  SECTION("same key in different mappings is fine") {
    CHECK(reader_error(dir.write("t.yaml", "a: {k: 1}\nb: {k: 2}\nc: [{k: 1}, {k: 2}]\n")) ==
          "no error");
  }
}

TEST_CASE("Keys that are not strings are refused with a ConfigError, not a YAML exception") {
  test::TempDir dir;
  const std::string list_key = dir.write("t.yaml", "a:\n  ? [x, y]\n  : 1\n");
  CHECK_THAT(reader_error(list_key),
             Contains(list_key + ":2: a: a key must be a plain string, not a list"));
  const std::string map_key = dir.write("m.yaml", "? {x: 1}\n: 1\n");
  CHECK_THAT(reader_error(map_key), Contains("a key must be a plain string, not a mapping"));
  const std::string null_key = dir.write("n.yaml", "a:\n  ~: 1\n");
  CHECK_THAT(reader_error(null_key), Contains(":2: a: a key must be a plain string, not a null"));
  // Through the daemon loader as well (its key checks convert keys to strings).
  CHECK_THAT(loader_error(list_key), Contains("a key must be a plain string"));
}

TEST_CASE("Pathological trees are refused promptly: deep nesting, self alias, alias bomb") {
  test::TempDir dir;
  const std::string deep =
      dir.write("deep.yaml", "a: " + std::string(100, '[') + std::string(100, ']') + "\n");
  CHECK_THAT(reader_error(deep), Contains("nested deeper than 64 levels"));
  // yaml-cpp resolves an alias inside its own anchor to the node itself: a cycle.
  for (const char* cycle : {"a: &x [*x]\n", "a: &x {b: *x}\n"}) {
    CHECK_THAT(reader_error(dir.write("cycle.yaml", cycle)),
               Contains("nested deeper than 64 levels (or an alias refers to itself)"));
  }
  // 10 levels of 10 aliases each: 10^10 nodes when walked, 300 bytes of text.
  std::string bomb = "l0: &l0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i <= 10; ++i) {
    const std::string p = "*l" + std::to_string(i - 1);
    bomb += "l" + std::to_string(i) + ": &l" + std::to_string(i) + " [" + p;
    for (int k = 1; k < 10; ++k) {
      bomb += ", " + p;
    }
    bomb += "]\n";
  }
  CHECK_THAT(reader_error(dir.write("bomb.yaml", bomb)), Contains("more than 20000 YAML nodes"));
}

TEST_CASE("A configuration path that is a FIFO, a directory or too large is refused at once") {
  test::TempDir dir;
  // A FIFO with no writer: a blocking open would wait forever, so the reader runs in a child
  // that SIGALRM ends after 5 s if it blocks.
  const std::string fifo = dir.path() + "/fifo.yaml";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK(reader_error_within_5_s(fifo) ==
        fifo + ": cannot read the configuration file: not a regular file");
  CHECK(reader_error(dir.path()) ==
        dir.path() + ": cannot read the configuration file: not a regular file");
  // A scenario path in the configuration goes through the same reader.
  const std::string big = dir.path() + "/big.yaml";
  const int fd = ::open(big.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  REQUIRE(fd >= 0);
  REQUIRE(::ftruncate(fd, (1 << 20) + 1) == 0);  // sparse
  ::close(fd);
  CHECK(reader_error(big) == big + ": the configuration file is 1048577 bytes, more than 1048576");
  CHECK_THAT(reader_error(dir.path() + "/none.yaml"),
             Contains("none.yaml: cannot open the configuration file: No such file or directory"));
}
