// The PCA9685 lock: two opens in one process, two processes, a holder killed
// with SIGKILL, two lock directories. A regular file in a temporary directory stands in for the
// i2c-dev node (flock does not care what the inode is) and the directory holds the lock file.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>

#include "adpilot/hal/linux/device_lock.hpp"
#include "support/files.hpp"
#include "support/temp_dir.hpp"

namespace {

using adpilot::hal::linux_::DeviceBusyError;
using adpilot::hal::linux_::DeviceLock;
using adpilot::hal::linux_::DeviceLockConfig;

// The message a second process gets, and the PID it names.
struct Busy {
  bool busy = false;
  pid_t holder = 0;
  std::string message;
};
Busy try_lock(const DeviceLockConfig& c) {
  Busy b;
  try {
    const DeviceLock lock(c);
  } catch (const DeviceBusyError& e) {
    b.busy = true;
    b.holder = e.holder();
    b.message = e.what();
  }
  return b;
}

// A child that takes the lock, says so on a pipe and then waits to be killed.
struct Holder {
  pid_t pid = -1;
};
Holder spawn_holder(const DeviceLockConfig& c) {
  int ready[2];
  REQUIRE(pipe(ready) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    close(ready[0]);
    try {
      const DeviceLock lock(c);
      const char ok = 'L';
      (void)!write(ready[1], &ok, 1);
      for (;;) {
        pause();  // until SIGKILL
      }
    } catch (...) {
      _exit(1);
    }
  }
  close(ready[1]);
  char ch = 0;
  REQUIRE(read(ready[0], &ch, 1) == 1);  // blocks until the child holds the lock
  REQUIRE(ch == 'L');
  close(ready[0]);
  return Holder{pid};
}

void kill_and_reap(pid_t pid) {
  REQUIRE(kill(pid, SIGKILL) == 0);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);  // after this the kernel has released its flocks
  REQUIRE(WIFSIGNALED(status));
}

}  // namespace

TEST_CASE("a second open of a locked PCA9685 fails naming the holder's PID, and release frees it",
          "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-7", "");
  const DeviceLockConfig c{node, 0x40, dir.path()};
  const std::string lock_file = dir.path() + "/pca9685-i2c-7-0x40.lock";
  {
    const DeviceLock first(c);
    REQUIRE(first.lock_file_path() == lock_file);
    REQUIRE(first.warning().empty());
    REQUIRE(adpilot::test::file_text(lock_file) == std::to_string(getpid()) + "\n");
    const Busy second = try_lock(c);
    REQUIRE(second.busy);
    REQUIRE(second.holder == getpid());
    REQUIRE(second.message.find("PCA9685 on " + node + " address 0x40 is in use by PID " +
                                std::to_string(getpid())) == 0);
    REQUIRE(second.message.find(lock_file) != std::string::npos);
  }
  REQUIRE(adpilot::test::file_text(lock_file).empty());  // released: no PID left behind
  REQUIRE_FALSE(try_lock(c).busy);
}

TEST_CASE(
    "two processes: the second is refused while the first lives, and gets the lock once it "
    "is SIGKILLed",
    "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-8", "");
  const DeviceLockConfig c{node, 0x40, dir.path()};
  const Holder h = spawn_holder(c);
  const Busy busy = try_lock(c);
  REQUIRE(busy.busy);
  REQUIRE(busy.holder == h.pid);
  REQUIRE(busy.message.find("is in use by PID " + std::to_string(h.pid)) != std::string::npos);

  // A crashed holder: its PID stays in the file, the kernel drops its flocks with the process.
  kill_and_reap(h.pid);
  REQUIRE(adpilot::test::file_text(dir.path() + "/pca9685-i2c-8-0x40.lock") ==
          std::to_string(h.pid) + "\n");
  const DeviceLock now(c);
  REQUIRE(adpilot::test::file_text(now.lock_file_path()) == std::to_string(getpid()) + "\n");
}

TEST_CASE("the i2c-dev node lock excludes a process with another lock directory",
          "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  adpilot::test::TempDir other;
  const std::string node = dir.write("i2c-8", "");
  const Holder h = spawn_holder({node, 0x40, dir.path()});
  const Busy busy = try_lock({node, 0x40, other.path()});
  REQUIRE(busy.busy);
  REQUIRE(busy.message.find("PCA9685 on " + node + " address 0x40 is in use by") == 0);
  REQUIRE(busy.message.find("i2c-dev node is locked") != std::string::npos);
  // /proc/locks names the holder when it is readable (not inside the service sandbox).
  if (std::ifstream("/proc/locks").good()) {
    REQUIRE(busy.holder == h.pid);
  }
  // ... and with no lock file at all: the node alone.
  REQUIRE(try_lock({node, 0x40, ""}).busy);
  kill_and_reap(h.pid);
  REQUIRE_FALSE(try_lock({node, 0x40, other.path()}).busy);
}

TEST_CASE("the lock file is keyed by bus (symlinks resolved) and address", "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-5", "");
  const std::string alias = dir.path() + "/pwm-board";
  REQUIRE(symlink(node.c_str(), alias.c_str()) == 0);
  REQUIRE(DeviceLock::lock_file_name(node, 0x41) == "pca9685-i2c-5-0x41.lock");
  REQUIRE(DeviceLock::lock_file_name(alias, 0x41) == "pca9685-i2c-5-0x41.lock");
  REQUIRE(DeviceLock::lock_file_name("/dev/i2c-8", 0x40) == "pca9685-i2c-8-0x40.lock");
  // The alias and the node are one device: the second open is refused.
  const DeviceLock first({node, 0x41, dir.path()});
  REQUIRE(try_lock({alias, 0x41, dir.path()}).busy);
}

TEST_CASE("a missing lock directory is created, an unusable one leaves the node lock and a warning",
          "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  const std::string node = dir.write("i2c-8", "");
  const std::string sub = dir.path() + "/run";
  {
    const DeviceLock lock({node, 0x40, sub});
    REQUIRE(lock.warning().empty());
    REQUIRE(lock.lock_file_path() == sub + "/pca9685-i2c-8-0x40.lock");
  }
  REQUIRE(unlink((sub + "/pca9685-i2c-8-0x40.lock").c_str()) == 0);
  REQUIRE(rmdir(sub.c_str()) == 0);
  // A lock directory below a regular file cannot exist.
  const DeviceLock lock({node, 0x40, node + "/sub"});
  REQUIRE(lock.warning().find("only the i2c-dev node is locked") != std::string::npos);
  REQUIRE(lock.lock_file_path().empty());
  REQUIRE(try_lock({node, 0x40, dir.path()}).busy);  // still exclusive
}

TEST_CASE("a missing i2c-dev node is reported as such, not as a lock", "[stop-path][lock]") {
  adpilot::test::TempDir dir;
  try {
    const DeviceLock lock({dir.path() + "/i2c-99", 0x40, dir.path()});
    FAIL("no error");
  } catch (const DeviceBusyError&) {
    FAIL("reported as busy");
  } catch (const std::system_error& e) {
    REQUIRE(std::string(e.what()).find("no such I2C adapter") != std::string::npos);
  }
}
