// DeviceLock: flock on the i2c-dev node plus a PID lock file keyed by bus and address.
#include "adpilot/hal/linux/device_lock.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include "adpilot/hal/linux/linux_i2c_bus.hpp"

namespace adpilot::hal::linux_ {
namespace {

// Closes the descriptor unless released (the constructor throws half-way).
class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) {
      ::close(fd_);
    }
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  void reset(int fd) {
    if (fd_ >= 0) {
      ::close(fd_);
    }
    fd_ = fd;
  }
  int release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }

 private:
  int fd_;
};

std::string hex_address(std::uint8_t address) {
  char text[8];
  std::snprintf(text, sizeof text, "0x%02x", static_cast<unsigned>(address));
  return text;
}

std::string busy_message(const DeviceLockConfig& c, pid_t pid, const std::string& lock_file) {
  std::string text =
      "PCA9685 on " + c.device_path + " address " + hex_address(c.address) + " is in use by ";
  if (pid > 0) {
    text += "PID " + std::to_string(pid);
  } else {
    text += "another process (PID unknown)";
  }
  text += lock_file.empty() ? " (the i2c-dev node is locked)" : " (lock file " + lock_file + ")";
  text += pid > 0 ? ": stop it first (systemctl stop adpilotd, or kill " + std::to_string(pid) + ")"
                  : ": stop the other adpilotd / adpilot pwm first";
  return text;
}

bool would_block(int e) {
  return e == EWOULDBLOCK || e == EAGAIN;
}

}  // namespace

std::string DeviceLock::lock_file_name(const std::string& device_path, std::uint8_t address) {
  std::string bus = device_path;
  char resolved[PATH_MAX];
  if (::realpath(device_path.c_str(), resolved) != nullptr) {
    bus = resolved;
  }
  const auto slash = bus.find_last_of('/');
  if (slash != std::string::npos) {
    bus = bus.substr(slash + 1);
  }
  for (char& ch : bus) {
    const bool keep = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                      (ch >= '0' && ch <= '9') || ch == '-' || ch == '_' || ch == '.';
    if (!keep) {
      ch = '_';
    }
  }
  return "pca9685-" + bus + "-" + hex_address(address) + ".lock";
}

DeviceLock::DeviceLock(const DeviceLockConfig& config) {
  // The node first: a device that is not there is the error to report, not the lock.
  Fd node(::open(config.device_path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY));
  if (node.get() < 0) {
    const int e = errno;
    throw std::system_error(
        e, std::generic_category(),
        i2c_setup_error_message(config.device_path, config.address, "open (for the lock)", e));
  }
  Fd file;
  bool writable = false;
  if (!config.lock_dir.empty()) {
    lock_file_path_ = config.lock_dir + "/" + lock_file_name(config.device_path, config.address);
    constexpr int kFlags = O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NOCTTY;
    file.reset(::open(lock_file_path_.c_str(), kFlags, 0644));
    if (file.get() < 0 && errno == ENOENT && ::mkdir(config.lock_dir.c_str(), 0755) == 0) {
      file.reset(::open(lock_file_path_.c_str(), kFlags, 0644));
    }
    writable = file.get() >= 0;
    if (file.get() < 0 && (errno == EACCES || errno == EPERM || errno == EROFS)) {
      // Another user's lock file (the service's, for a bench user): it can still be locked.
      file.reset(::open(lock_file_path_.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NOCTTY));
    }
    if (file.get() < 0) {
      warning_ = "lock file " + lock_file_path_ + ": " + std::strerror(errno) +
                 "; only the i2c-dev node is locked (no PID recorded)";
      lock_file_path_.clear();
    } else if (::flock(file.get(), LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      if (!would_block(e)) {
        throw std::system_error(e, std::generic_category(), "flock " + lock_file_path_);
      }
      pid_t pid = read_lock_file_pid(lock_file_path_);
      if (pid == 0) {
        pid = flock_holder_from_proc(file.get());
      }
      throw DeviceBusyError(busy_message(config, pid, lock_file_path_), pid);
    } else if (!writable) {
      warning_ = "lock file " + lock_file_path_ + " is read-only here: no PID recorded";
    }
  }
  if (::flock(node.get(), LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    if (!would_block(e)) {
      throw std::system_error(e, std::generic_category(), "flock " + config.device_path);
    }
    // Held by a process with another lock directory (or none): /proc/locks may name it.
    const pid_t pid = flock_holder_from_proc(node.get());
    throw DeviceBusyError(busy_message(config, pid, ""), pid);
  }
  if (writable) {
    char text[32];
    const int n = std::snprintf(text, sizeof text, "%ld\n", static_cast<long>(::getpid()));
    if (::ftruncate(file.get(), 0) == 0 &&
        ::pwrite(file.get(), text, static_cast<std::size_t>(n), 0) == n) {
      wrote_pid_ = true;
    } else {
      warning_ = "lock file " + lock_file_path_ + ": cannot write the PID: " + std::strerror(errno);
    }
  }
  node_fd_ = node.release();
  file_fd_ = file.release();
}

DeviceLock::~DeviceLock() {
  if (wrote_pid_) {
    // Still locked here, so nobody else is writing it; empty means "not held".
    (void)::ftruncate(file_fd_, 0);
  }
  if (file_fd_ >= 0) {
    ::close(file_fd_);
  }
  if (node_fd_ >= 0) {
    ::close(node_fd_);
  }
}

std::string default_lock_dir() {
  const char* dir = std::getenv("RUNTIME_DIRECTORY");
  if (dir != nullptr && *dir != '\0') {
    const std::string all = dir;
    return all.substr(0, all.find(':'));  // systemd lists several directories colon-separated
  }
  return "/run/adpilot";
}

pid_t read_lock_file_pid(const std::string& lock_file_path) {
  Fd f(::open(lock_file_path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY));
  if (f.get() < 0) {
    return 0;
  }
  char text[32] = {};
  const ssize_t n = ::read(f.get(), text, sizeof text - 1);
  if (n <= 0) {
    return 0;
  }
  char* end = nullptr;
  const long pid = std::strtol(text, &end, 10);
  return (end != text && pid > 0 && pid <= INT_MAX) ? static_cast<pid_t>(pid) : 0;
}

pid_t flock_holder_from_proc(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    return 0;
  }
  // proc(5): "1: FLOCK  ADVISORY  WRITE 1234 08:02:131072 0 EOF"; waiters have "->" after the id.
  char want[64];
  std::snprintf(want, sizeof want, "%02x:%02x:%llu", major(st.st_dev), minor(st.st_dev),
                static_cast<unsigned long long>(st.st_ino));
  std::ifstream in("/proc/locks");
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string id, kind, mode, access, device;
    long pid = 0;
    if (!(s >> id >> kind) || kind == "->" || kind != "FLOCK") {
      continue;
    }
    if (s >> mode >> access >> pid >> device && device == want && pid > 0) {
      return static_cast<pid_t>(pid);
    }
  }
  return 0;
}

bool process_exists(pid_t pid) {
  return pid > 0 && (::kill(pid, 0) == 0 || errno == EPERM);
}

}  // namespace adpilot::hal::linux_
