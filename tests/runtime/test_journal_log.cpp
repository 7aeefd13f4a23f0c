// The car's log for the journal (runtime/journal_log.hpp). Truth: sd-daemon(3)'s "<N>" prefix
// with syslog(3)'s numbers, systemd.exec(5)'s $JOURNAL_STREAM = "<device>:<inode>", and the
// daemon's own log lines as its tests see them.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/runtime/journal_log.hpp"
#include "support/temp_dir.hpp"

using adpilot::runtime::classify_log_line;
using adpilot::runtime::JournalLog;
using adpilot::runtime::LogPriority;

TEST_CASE("the daemon's lines get the journal priority their wording says") {
  struct Case {
    const char* line;
    LogPriority p;
  };
  const Case cases[] = {
      {"tick 2093: FAULT implausible position: outputs neutral", LogPriority::kError},
      {"gain save FAILED (the previous file is intact): disk full", LogPriority::kError},
      {"tick 544: stopping (exit code 3): fault with safety.on_fault: exit", LogPriority::kError},
      {"adpilotd: warning: stale lock file", LogPriority::kWarning},
      {"tick 161: learning in speed bin 0: REVERTED to the previous gain (trial breached "
       "(lateral offset): |x1| 0.1 m > 0.1 m after 2 of 19 ticks)",
       LogPriority::kWarning},
      {"tick 2093: disengaged: outputs neutral", LogPriority::kWarning},
      {"tick 78: command ENGAGE refused: fault active", LogPriority::kWarning},
      {"learning window NOT written: cannot create /x", LogPriority::kWarning},
      {"tick 300: fault cleared: position", LogPriority::kNotice},
      {"tick 14: engaged (autonomous)", LogPriority::kNotice},
      {"tick 161: learning in speed bin 0: K = [0.75, 0.04, 0.95, 0.11] accepted (trial passed)",
       LogPriority::kNotice},
      {"gains saved to /var/lib/adpilot/gains.txt", LogPriority::kNotice},
      {"tick 186: manoeuvre keep_lane -> change_lane, target lane 1", LogPriority::kNotice},
      {"tick 0: PCA9685 ready: prescale 121, 50.029 Hz", LogPriority::kInfo},
      {"learning window written to /w.csv (101 ticks, 133 fixes, 830 gyro samples)",
       LogPriority::kInfo},
  };
  for (const Case& c : cases) {
    INFO(c.line);
    CHECK(classify_log_line(c.line) == c.p);
  }
  LogPriority p{};
  CHECK(adpilot::runtime::parse_log_priority("warning", &p));
  CHECK(p == LogPriority::kWarning);
  CHECK_FALSE(adpilot::runtime::parse_log_priority("warn", &p));
}

TEST_CASE("$JOURNAL_STREAM names the stream by device and inode") {
  adpilot::test::TempDir dir;
  const std::string path = dir.path() + "/stream";
  const int fd = ::open(path.c_str(), O_CREAT | O_WRONLY, 0600);
  REQUIRE(fd >= 0);
  struct stat st {};
  REQUIRE(::fstat(fd, &st) == 0);
  const std::string mine = std::to_string(static_cast<unsigned long long>(st.st_dev)) + ":" +
                           std::to_string(static_cast<unsigned long long>(st.st_ino));
  CHECK(adpilot::runtime::stream_is_journal(fd, mine.c_str()));
  const std::string other = std::to_string(static_cast<unsigned long long>(st.st_dev)) + ":" +
                            std::to_string(static_cast<unsigned long long>(st.st_ino) + 1);
  CHECK_FALSE(adpilot::runtime::stream_is_journal(fd, other.c_str()));
  for (const char* bad : {"", ":", "12", "12:", ":34", "12:34x", "a:b", "12:34:56"}) {
    INFO(bad);
    CHECK_FALSE(adpilot::runtime::stream_is_journal(fd, bad));
  }
  CHECK_FALSE(adpilot::runtime::stream_is_journal(fd, nullptr));
  ::close(fd);
}

namespace {

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> out;
  for (std::string l; std::getline(f, l);) {
    out.push_back(l);
  }
  return out;
}

}  // namespace

TEST_CASE("the log writes every line in order with its priority and drops below the level") {
  adpilot::test::TempDir dir;
  const std::string path = dir.path() + "/log";
  const int fd = ::open(path.c_str(), O_CREAT | O_WRONLY | O_TRUNC, 0600);
  REQUIRE(fd >= 0);
  {
    JournalLog log(LogPriority::kNotice, true, fd);
    log.write("tick 14: engaged (autonomous)");
    log.write("tick 0: PCA9685 ready");  // info: below notice, not written
    log.write("tick 20: FAULT position stale: outputs neutral");
    for (int i = 0; i < 500; ++i) {  // fewer than the queue holds: none lost
      log.write("tick " + std::to_string(100 + i) + ": manoeuvre keep_lane -> keep_lane");
    }
    CHECK(log.dropped() == 0);
  }  // the destructor writes what is queued
  ::close(fd);
  const std::vector<std::string> lines = lines_of(path);
  REQUIRE(lines.size() == 502);
  CHECK(lines[0] == "<5>tick 14: engaged (autonomous)");
  CHECK(lines[1] == "<3>tick 20: FAULT position stale: outputs neutral");
  for (int i = 0; i < 500; ++i) {
    REQUIRE(lines[static_cast<std::size_t>(2 + i)] ==
            "<5>tick " + std::to_string(100 + i) + ": manoeuvre keep_lane -> keep_lane");
  }
  // Not the journal (a terminal, a file): the same lines without the prefix.
  const int fd2 = ::open(path.c_str(), O_WRONLY | O_TRUNC);
  REQUIRE(fd2 >= 0);
  {
    JournalLog log(LogPriority::kDebug, false, fd2);
    log.write("tick 0: PCA9685 ready");
  }
  ::close(fd2);
  CHECK(lines_of(path) == std::vector<std::string>{"tick 0: PCA9685 ready"});
}
