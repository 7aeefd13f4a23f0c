// Gain store against hostile paths: a FIFO returns at once with a clear error
// instead of blocking forever, an oversized (sparse) file is refused unread, a directory is
// refused, the size limit is exactly the longest file the writer can produce, and the orphan
// temp files of interrupted saves are removed at start while every other file is kept.
#include <catch2/catch.hpp>

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "adpilot/runtime/gain_store.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot::runtime;
using adpilot::test::TempDir;
using Catch::Matchers::Contains;
using Status = GainLoadResult::Status;

namespace {

const std::vector<double> kFileEdges{0.0, 0.5, 1.0, 1.5};
const std::vector<double> kFileK0{1.0, 2.0, 3.0, 4.0};

bool exists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

void touch(const std::string& path, const std::string& text = "x") {
  std::ofstream(path, std::ios::binary) << text;
  REQUIRE(exists(path));
}

// Runs store.load() in a child process and returns its message, or fails the test if no answer
// comes within `timeout_ms` (the child is then killed: a blocked open() cannot be interrupted
// from inside the test process).
std::string load_in_child(const std::string& path, int timeout_ms) {
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(fds[0]);
    GainStore store(path, kFileEdges, kFileK0);
    const GainLoadResult r = store.load();
    const std::string line =
        std::string(r.status == Status::kRejected ? "rejected: " : "other: ") + r.message;
    const ssize_t n = ::write(fds[1], line.data(), line.size());
    ::_exit(n == static_cast<ssize_t>(line.size()) ? 0 : 1);
  }
  ::close(fds[1]);
  pollfd p{fds[0], POLLIN, 0};
  const int ready = ::poll(&p, 1, timeout_ms);
  std::string out;
  if (ready == 1) {
    char buf[1024];
    ssize_t n = 0;
    while ((n = ::read(fds[0], buf, sizeof buf)) > 0) {
      out.append(buf, static_cast<std::size_t>(n));
    }
  } else {
    ::kill(pid, SIGKILL);
  }
  ::close(fds[0]);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  if (ready != 1) {
    FAIL("load() did not return within " << timeout_ms << " ms (blocked on " << path << ")");
  }
  CHECK(WIFEXITED(status));
  return out;
}

// The nearest double at or below v whose "%.17g" text has the full 24 characters (%g drops
// trailing zeros, so some values print shorter).
double longest_near(double v) {
  char buf[40];
  while (std::snprintf(buf, sizeof buf, "%.17g", v) < 24) {
    v = std::nextafter(v, -1.0);
  }
  return v;
}

long max_rss_kib() {
  rusage u{};
  REQUIRE(::getrusage(RUSAGE_SELF, &u) == 0);
  return u.ru_maxrss;
}

// Lets a save run up to the rename and then ends the process, as a SIGKILL there would.
class DieBeforeRename final : public FileOps {
 public:
  int create_temp(std::string& t) override { return real_.create_temp(t); }
  int write_all(int fd, const char* d, std::size_t n) override { return real_.write_all(fd, d, n); }
  int sync(int fd) override { return real_.sync(fd); }
  int close_fd(int fd) override { return real_.close_fd(fd); }
  int rename_file(const std::string&, const std::string&) override { ::_exit(0); }
  int sync_directory(const std::string& d) override { return real_.sync_directory(d); }
  int remove_file(const std::string& p) override { return real_.remove_file(p); }

 private:
  PosixFileOps real_;
};

// A real orphan: a child process saves and dies before the rename.
void make_real_orphan(const std::string& path) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    GainStore s(path, kFileEdges, kFileK0);
    const double k[] = {5, 6, 7, 8};
    s.set_learned(0, k, 4);
    DieBeforeRename ops;
    s.save(ops);
    ::_exit(1);  // not reached: rename_file() exits
  }
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  REQUIRE((WIFEXITED(status) && WEXITSTATUS(status) == 0));
}

}  // namespace

TEST_CASE("A FIFO as gains file returns at once with a clear error (never blocks)") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  REQUIRE(::mkfifo(path.c_str(), 0600) == 0);
  // No writer ever opens the FIFO: a blocking open() would wait forever.
  const std::string out = load_in_child(path, 5000);
  CHECK_THAT(out, Contains("rejected: ") && Contains(path) && Contains("a FIFO") &&
                      Contains("not a regular file") && Contains("using K0"));
}

TEST_CASE("The size limit is exactly the longest file the writer can produce") {
  // Independent check of max_file_size(): a table with every bin learned and every value
  // printed at the longest "%.17g" text (24 characters) serializes to exactly that size.
  for (const auto& shape : {std::pair<std::size_t, std::size_t>{3, 4}, {16, 6}, {1, 1}, {12, 2}}) {
    std::vector<double> edges;
    for (std::size_t i = 0; i <= shape.first; ++i) {
      edges.push_back(longest_near(-DBL_MIN * static_cast<double>(shape.first - i + 1)));
    }
    const std::vector<double> k0(shape.second, -DBL_MIN);
    GainStore store("x", edges, k0);
    for (std::size_t b = 0; b < store.bin_count(); ++b) {
      REQUIRE(store.set_learned(b, k0.data(), k0.size()));
    }
    INFO(shape.first << " bins of " << shape.second);
    CHECK(store.serialize().size() == store.max_file_size());
    CHECK(GainStore::max_file_size(shape.first, shape.second) == store.max_file_size());
  }
  CHECK(GainStore::max_file_size(3, 4) == 485);  // the figures in gain_store.hpp
  CHECK(GainStore::max_file_size(16, 6) == 2994);
}

TEST_CASE("A file at the limit loads, one byte over is refused unread") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  // Longest possible valid file for this configuration: all bins learned, longest numbers.
  const std::vector<double> edges{-4 * DBL_MIN, -3 * DBL_MIN, -2 * DBL_MIN, -DBL_MIN};
  const std::vector<double> k0(4, -DBL_MIN);
  GainStore full(path, edges, k0);
  for (std::size_t b = 0; b < 3; ++b) {
    REQUIRE(full.set_learned(b, k0.data(), 4));
  }
  REQUIRE(full.save().empty());
  GainStore reader(path, edges, k0);
  CHECK(reader.load().status == Status::kLoaded);

  // One more byte (a newline after the checksum line): refused for its size, not its content.
  { std::ofstream(path, std::ios::binary | std::ios::app) << "\n"; }
  const GainLoadResult r = reader.load();
  CHECK(r.status == Status::kRejected);
  CHECK_THAT(r.message, Contains("too large: 486 bytes, more than the 485 bytes"));
  CHECK_FALSE(reader.is_learned(0));
}

TEST_CASE("A 1 GiB sparse file is refused at once, without reading it into memory") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  REQUIRE(fd >= 0);
  REQUIRE(::ftruncate(fd, 1LL << 30) == 0);  // sparse: no disk blocks
  ::close(fd);
  const long rss_before = max_rss_kib();
  GainStore store(path, kFileEdges, kFileK0);
  const GainLoadResult r = store.load();
  CHECK(r.status == Status::kRejected);
  CHECK_THAT(r.message, Contains(path) && Contains("too large: 1073741824 bytes") &&
                            Contains("more than the 485 bytes") && Contains("using K0"));
  // Reading it whole (as before) raises the peak RSS by over 1 GiB; bounded reading by nothing.
  CHECK(max_rss_kib() - rss_before < 64 * 1024);
}

TEST_CASE("Orphan temp files of this gains file are removed at start, nothing else") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  GainStore store(path, kFileEdges, kFileK0);
  const double k[] = {9, 8, 7, 6};
  REQUIRE(store.set_learned(1, k, 4));
  REQUIRE(store.save().empty());

  make_real_orphan(path);  // what a kill during save() really leaves
  std::vector<std::string> orphans;
  if (DIR* d = ::opendir(dir.path().c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n.rfind("gains.txt.tmp.", 0) == 0) {
        orphans.push_back(n);
      }
    }
    ::closedir(d);
  }
  REQUIRE(orphans.size() == 1);
  touch(dir.path() + "/gains.txt.tmp.Ab3dE9");  // a second one, name as mkstemp makes them
  orphans.push_back("gains.txt.tmp.Ab3dE9");
  std::sort(orphans.begin(), orphans.end());

  const std::vector<std::string> keep{
      "gains.txt.tmp.abc12",     // 5 random characters
      "gains.txt.tmp.abc1234",   // 7
      "gains.txt.tmp.ab-123",    // not in [A-Za-z0-9]
      "gains.txt.tmp.XXXXXX.x",  // something after the name
      "other.txt.tmp.Ab3dE9",    // another file's temp file
      "xgains.txt.tmp.Ab3dE9",   // another file's temp file
      "gains.txt.bak",           // the user's
  };
  for (const std::string& n : keep) {
    touch(dir.path() + "/" + n);
  }
  // A symbolic link and a directory with a matching name are not ours either.
  TempDir outside;
  const std::string target = outside.write("precious", "keep me");
  REQUIRE(::symlink(target.c_str(), (dir.path() + "/gains.txt.tmp.Lnk123").c_str()) == 0);
  REQUIRE(::mkdir((dir.path() + "/gains.txt.tmp.Dir123").c_str(), 0700) == 0);

  const TempCleanup c = store.remove_orphan_temp_files();
  CHECK(c.removed == orphans);
  for (const std::string& n : orphans) {
    CHECK_FALSE(exists(dir.path() + "/" + n));
    CHECK_THAT(c.message, Contains(n));
  }
  CHECK_THAT(c.message, Contains("removed 2 temporary files of " + path));
  for (const std::string& n : keep) {
    CHECK(exists(dir.path() + "/" + n));
  }
  CHECK(exists(dir.path() + "/gains.txt.tmp.Lnk123"));
  CHECK(exists(target));
  CHECK(exists(dir.path() + "/gains.txt.tmp.Dir123"));
  CHECK_THAT(c.message, Contains("gains.txt.tmp.Dir123 kept: it is a directory"));
  CHECK(::rmdir((dir.path() + "/gains.txt.tmp.Dir123").c_str()) == 0);  // TempDir unlinks files

  // The saved file itself is untouched and still loads.
  GainStore reloaded(path, kFileEdges, kFileK0);
  CHECK(reloaded.load().status == Status::kLoaded);
  CHECK(reloaded.is_learned(1));

  // Nothing left to do: no message.
  const TempCleanup again = store.remove_orphan_temp_files();
  CHECK(again.removed.empty());
  CHECK_THAT(again.message, !Contains("removed"));
}

TEST_CASE("A temp file locked by a save in progress is kept") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  // The saver's own create step takes the lock; this is the descriptor a live save holds.
  PosixFileOps ops;
  std::string tmp = path + ".tmp.XXXXXX";
  const int fd = ops.create_temp(tmp);
  REQUIRE(fd >= 0);
  GainStore store(path, kFileEdges, kFileK0);
  const TempCleanup busy = store.remove_orphan_temp_files();
  CHECK(busy.removed.empty());
  CHECK(exists(tmp));
  CHECK_THAT(busy.message, Contains("a save in progress holds its lock"));
  REQUIRE(ops.close_fd(fd) == 0);  // the save ends (or its process dies): the lock goes
  const TempCleanup freed = store.remove_orphan_temp_files();
  CHECK(freed.removed.size() == 1);
  CHECK_FALSE(exists(tmp));
}

TEST_CASE("A missing directory is not an error for the cleanup") {
  GainStore store("/nonexistent-adpilot-dir/gains.txt", kFileEdges, kFileK0);
  const TempCleanup c = store.remove_orphan_temp_files();
  CHECK(c.removed.empty());
  CHECK(c.message.empty());
}

TEST_CASE("Subnormal learned gains survive a save and a restart (found by fuzz_gain_file)") {
  // strtod() sets ERANGE for a subnormal result (C11 7.22.1.3: underflow) although the value is
  // exact; the reader refused such files, so a saved gain was lost at the next start.
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  GainStore before(path, kFileEdges, kFileK0);
  const double k[] = {4.9406564584124654e-324, 1.0, 2.2250738585072009e-308, -1e-310};
  REQUIRE(before.set_learned(0, k, 4));
  REQUIRE(before.save().empty());
  GainStore after(path, kFileEdges, kFileK0);
  const GainLoadResult r = after.load();
  INFO(r.message);
  REQUIRE(r.status == Status::kLoaded);
  CHECK(after.gain_for_bin(0) == std::vector<double>(k, k + 4));
  // Overflow (also ERANGE, result HUGE_VAL) is still refused.
  std::string text = before.serialize();
  const std::string body = text.substr(0, text.rfind("crc32="));
  for (const char* bad : {"1e999", "-1e400"}) {
    std::string b = body;
    b.replace(b.find("bin.0=") + 6, b.find(',', b.find("bin.0=")) - b.find("bin.0=") - 6, bad);
    char crc[32];
    std::snprintf(crc, sizeof crc, "crc32=0x%08x\n", crc32(b.data(), b.size()));
    GainStore s(path, kFileEdges, kFileK0);
    INFO(bad);
    CHECK(s.load_text(b + crc).status == Status::kRejected);
  }
}
