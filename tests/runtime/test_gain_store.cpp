// Gain store: CRC-32 known answer, the table it hands the controller, round trip and restart,
// rejection of corrupt, truncated, wrong-version and foreign files with a clear message, and atomic
// replacement.
#include <catch2/catch.hpp>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/runtime/gain_store.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

using namespace adpilot::runtime;
using adpilot::test::TempDir;
using Catch::Matchers::Contains;
using Status = GainLoadResult::Status;

namespace {

const std::vector<double> kEdges{0.0, 0.5, 1.0, 1.5};
const std::vector<double> kK0{1.0, 2.0, 3.0, 4.0};

void write_raw(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

// A file with a valid checksum around any body (for content errors behind a good CRC).
std::string with_crc(const std::string& body) {
  char hex[16];
  std::snprintf(hex, sizeof(hex), "0x%08x", crc32(body.data(), body.size()));
  return body + "crc32=" + hex + "\n";
}

GainStore learned_store(const std::string& path) {
  GainStore store(path, kEdges, kK0);
  const double a[] = {0.1, -0.2, 1.0 / 3.0, 1e-300};
  const double c[] = {-5.5, 6.25, 7.0, 8.125};
  REQUIRE(store.set_learned(0, a, 4));
  REQUIRE(store.set_learned(2, c, 4));
  return store;
}

// Fails one step of the atomic replace with a chosen errno, otherwise does the real thing.
class FailingFileOps final : public FileOps {
 public:
  enum class Step { kNone, kCreate, kWrite, kSync, kClose, kRename, kSyncDir };
  FailingFileOps(Step step, int error) : step_(step), error_(error) {}
  int create_temp(std::string& t) override {
    return step_ == Step::kCreate ? -error_ : real_.create_temp(t);
  }
  int write_all(int fd, const char* data, std::size_t size) override {
    if (step_ == Step::kWrite) {
      real_.write_all(fd, data, size / 2);  // a partial temp file, as a full disk leaves it
      return error_;
    }
    return real_.write_all(fd, data, size);
  }
  int sync(int fd) override { return step_ == Step::kSync ? error_ : real_.sync(fd); }
  int close_fd(int fd) override {
    const int e = real_.close_fd(fd);
    return step_ == Step::kClose ? error_ : e;
  }
  int rename_file(const std::string& a, const std::string& b) override {
    return step_ == Step::kRename ? error_ : real_.rename_file(a, b);
  }
  int sync_directory(const std::string& d) override {
    return step_ == Step::kSyncDir ? error_ : real_.sync_directory(d);
  }
  int remove_file(const std::string& p) override { return real_.remove_file(p); }

 private:
  PosixFileOps real_;
  Step step_;
  int error_;
};

}  // namespace

TEST_CASE("CRC-32 matches the known-answer vector") {
  const std::string check = "123456789";
  CHECK(crc32(check.data(), check.size()) == 0xCBF43926U);
  CHECK(crc32("", 0) == 0U);
  // Incremental over two pieces equals one pass.
  CHECK(crc32(check.data() + 4, 5, crc32(check.data(), 4)) == 0xCBF43926U);
  const std::string fox = "The quick brown fox jumps over the lazy dog";
  CHECK(crc32(fox.data(), fox.size()) == 0x414FA339U);
}

TEST_CASE("The store's table is the schedule a controller starts from") {
  GainStore store("/nonexistent/gains", kEdges, kK0);
  const double k[] = {9, 8, 7, 6};
  REQUIRE(store.set_learned(1, k, 4));
  const adpilot::control::GainSchedule copy = store.schedule();
  CHECK(copy.is_learned(1));
  CHECK(copy.gain_for_bin(1) == std::vector<double>{9, 8, 7, 6});
  CHECK(copy.gain_for_bin(0) == kK0);
  CHECK(copy.bin_edges_mps() == kEdges);
  CHECK_THROWS_AS(GainStore("x", {0.0}, kK0), std::invalid_argument);
}

TEST_CASE("Gains survive a restart: a new store reads back exactly what was saved") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  {
    const GainStore before = learned_store(path);
    REQUIRE(before.save().empty());
  }
  GainStore after(path, kEdges, kK0);  // the 'restarted' daemon
  const GainLoadResult r = after.load();
  CHECK(r.status == Status::kLoaded);
  CHECK(r.learned_bins == 2);
  CHECK_THAT(r.message, Contains(path));
  CHECK(after.gain_for_bin(0) == std::vector<double>{0.1, -0.2, 1.0 / 3.0, 1e-300});  // bitwise
  CHECK(after.gain_for_bin(1) == kK0);
  CHECK(after.gain_for_bin(2) == std::vector<double>{-5.5, 6.25, 7.0, 8.125});
  CHECK(TempDir::list(dir.path()) == std::vector<std::string>{"gains.txt"});  // no temp file left
  CHECK_THAT(adpilot::test::file_text(path), Contains("adpilot-gains\nversion=1\n"));
}

TEST_CASE("A missing file is not an error: K0 everywhere") {
  TempDir dir;
  GainStore store(dir.path() + "/none.txt", kEdges, kK0);
  const GainLoadResult r = store.load();
  CHECK(r.status == Status::kMissing);
  CHECK_THAT(r.message, Contains("none.txt") && Contains("no gains file"));
}

TEST_CASE("Bad files are reported with the path and the reason, ignored, and K0 is used") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  const std::string good = learned_store(path).serialize();
  std::string corrupt = good;
  corrupt[corrupt.find("bin.2=-5.5") + 7] = '4';  // one digit of a gain
  std::string wrong_version = good;
  wrong_version.replace(wrong_version.find("version=1"), 9, "version=2");
  const std::string other_bins =
      GainStore(path, {0.0, 1.0, 2.0, 3.0}, kK0).serialize();  // foreign configuration
  const std::string other_size = GainStore(path, kEdges, {1.0, 2.0}).serialize();

  struct Case {
    const char* name;
    std::string text;
    const char* reason;
  };
  const std::vector<Case> cases{
      {"empty", "", "empty file"},
      {"foreign", "P6\n640 480\n\xff\xd8 binary", "not an adpilot gains file"},
      {"other program's yaml", "gains:\n  - 1.0\n", "not an adpilot gains file"},
      {"wrong version", wrong_version, "unsupported format version 2"},
      {"truncated in the middle", good.substr(0, good.size() / 2), "truncated"},
      {"truncated last newline", good.substr(0, good.size() - 1), "truncated"},
      {"corrupt digit", corrupt, "checksum mismatch"},
      {"other speed bins", other_bins, "differ from the configured"},
      {"other gain size", other_size, "does not match the configured K0 size"},
      {"good crc, unknown key",
       with_crc("adpilot-gains\nversion=1\ngain_size=4\n"
                "bin_edges_mps=0,0.5,1,1.5\nfoo=1\n"),
       "unknown key 'foo'"},
      {"good crc, nan gain",
       with_crc("adpilot-gains\nversion=1\ngain_size=4\n"
                "bin_edges_mps=0,0.5,1,1.5\nbin.0=1,nan,3,4\n"),
       "not a list of finite numbers"},
      {"good crc, bin out of range",
       with_crc("adpilot-gains\nversion=1\ngain_size=4\n"
                "bin_edges_mps=0,0.5,1,1.5\nbin.3=1,2,3,4\n"),
       "is not in 0..2"},
      {"good crc, missing edges", with_crc("adpilot-gains\nversion=1\ngain_size=4\n"),
       "missing bin_edges_mps"},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      write_raw(path, c.text);
      GainStore store = learned_store(path);  // learned values in memory must be dropped too
      const GainLoadResult r = store.load();
      INFO(r.message);
      CHECK(r.status == Status::kRejected);
      CHECK_THAT(r.message, Contains(path) && Contains(c.reason) && Contains("using K0"));
      for (std::size_t b = 0; b < store.bin_count(); ++b) {
        CHECK_FALSE(store.is_learned(b));
        CHECK(store.gain_for_bin(b) == kK0);
      }
    }
  }
}

TEST_CASE("Every truncation of a valid file is rejected, never half loaded") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  const std::string good = learned_store(path).serialize();
  for (std::size_t n = 0; n < good.size(); ++n) {
    write_raw(path, good.substr(0, n));
    GainStore store(path, kEdges, kK0);
    const GainLoadResult r = store.load();
    INFO("length " << n);
    REQUIRE(r.status == Status::kRejected);
    REQUIRE(store.gain_for_bin(0) == kK0);
  }
}

TEST_CASE("A path that is a directory is reported, not a crash") {
  TempDir dir;
  GainStore store(dir.path(), kEdges, kK0);
  const GainLoadResult r = store.load();
  CHECK(r.status == Status::kRejected);
  CHECK_THAT(r.message, Contains("cannot read") && Contains("a directory, not a regular file"));
}

TEST_CASE("A failing save leaves the previous file intact and no temp file behind") {
  using Step = FailingFileOps::Step;
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  REQUIRE(learned_store(path).save().empty());
  const std::string before = adpilot::test::file_text(path);

  GainStore changed(path, kEdges, kK0);
  const double k[] = {42, 43, 44, 45};
  REQUIRE(changed.set_learned(1, k, 4));

  struct Case {
    Step step;
    int error;
    const char* what;
  };
  for (const Case c : {Case{Step::kCreate, EACCES, "cannot create a temporary file"},
                       Case{Step::kWrite, ENOSPC, "write of the temporary file"},
                       Case{Step::kSync, EIO, "fsync of the temporary file"},
                       Case{Step::kClose, EIO, "close of the temporary file"},
                       Case{Step::kRename, EXDEV, "rename over the target"}}) {
    FailingFileOps ops(c.step, c.error);
    const std::string message = changed.save(ops);
    INFO(message);
    CHECK_THAT(message, Contains(path) && Contains(c.what) && Contains(std::strerror(c.error)));
    CHECK(adpilot::test::file_text(path) == before);
    CHECK(TempDir::list(dir.path()) == std::vector<std::string>{"gains.txt"});
    GainStore reloaded(path, kEdges, kK0);
    CHECK(reloaded.load().status == Status::kLoaded);
    CHECK_FALSE(reloaded.is_learned(1));
  }
  // The directory fsync fails after the rename: the new file is in place, and the caller is told
  // that its durability is in doubt.
  FailingFileOps ops(Step::kSyncDir, EIO);
  CHECK_THAT(changed.save(ops), Contains("fsync of the directory") && Contains("power loss"));
  GainStore reloaded(path, kEdges, kK0);
  CHECK(reloaded.load().status == Status::kLoaded);
  CHECK(reloaded.is_learned(1));
}

TEST_CASE("A real write failure (file-size limit, effective even for root) keeps the old file") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  REQUIRE(learned_store(path).save().empty());
  const std::string before = adpilot::test::file_text(path);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::signal(SIGXFSZ, SIG_IGN);  // write() then fails with EFBIG instead of killing us
    const rlimit tiny{16, 16};
    if (setrlimit(RLIMIT_FSIZE, &tiny) != 0) {
      _exit(10);
    }
    GainStore changed(path, kEdges, kK0);
    const double k[] = {42, 43, 44, 45};
    changed.set_learned(1, k, 4);
    const std::string message = changed.save();
    _exit(message.find("write of the temporary file") != std::string::npos &&
                  message.find("File too large") != std::string::npos
              ? 0
              : 11);
  }
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK(adpilot::test::file_text(path) == before);
  CHECK(TempDir::list(dir.path()) == std::vector<std::string>{"gains.txt"});
}

TEST_CASE("An unwritable directory keeps the old file (only checkable without root)") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  REQUIRE(learned_store(path).save().empty());
  const std::string before = adpilot::test::file_text(path);
  if (geteuid() == 0) {
    WARN("running as root: permissions do not stop root; covered by the injected failures");
    return;
  }
  REQUIRE(chmod(dir.path().c_str(), 0500) == 0);
  GainStore changed(path, kEdges, kK0);
  const std::string message = changed.save();
  chmod(dir.path().c_str(), 0700);
  CHECK_THAT(message, Contains("cannot create a temporary file") && Contains("Permission denied"));
  CHECK(adpilot::test::file_text(path) == before);
}

TEST_CASE("Saving again replaces the file with the new table") {
  TempDir dir;
  const std::string path = dir.path() + "/gains.txt";
  GainStore store = learned_store(path);
  REQUIRE(store.save().empty());
  store.clear_learned(0);
  const double k[] = {-1, -2, -3, -4};
  REQUIRE(store.set_learned(1, k, 4));
  REQUIRE(store.save().empty());
  GainStore reloaded(path, kEdges, kK0);
  const GainLoadResult r = reloaded.load();
  CHECK(r.status == Status::kLoaded);
  CHECK(r.learned_bins == 2);
  CHECK_FALSE(reloaded.is_learned(0));
  CHECK(reloaded.gain_for_speed(0.75) == std::vector<double>{-1, -2, -3, -4});
}
