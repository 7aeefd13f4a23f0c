// Pseudo-terminal for the simulator's Marvelmind stream (posix_openpt, raw mode, delivery wait).
#include "adpilot/hal/linux/pty.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <stdexcept>

namespace adpilot::hal::linux_ {
namespace {

std::int64_t now_ms() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000 + ts.tv_nsec / 1'000'000;
}

[[noreturn]] void fail(const char* what, int err) {
  throw std::runtime_error(std::string("pseudo-terminal: ") + what +
                           " failed: " + std::strerror(err));
}

void make_raw(int fd, const char* what) {
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    fail(what, errno);
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    fail(what, errno);
  }
}

}  // namespace

PseudoTerminal::PseudoTerminal() {
  master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (master_ < 0) {
    fail("posix_openpt", errno);
  }
  try {
    if (::grantpt(master_) != 0) {
      fail("grantpt", errno);
    }
    if (::unlockpt(master_) != 0) {
      fail("unlockpt", errno);
    }
    char name[128] = {};
    if (const int e = ::ptsname_r(master_, name, sizeof name); e != 0) {
      fail("ptsname_r", e);
    }
    slave_path_ = name;
    // Opened before anyone can set TIOCEXCL on the slave. It also keeps the slave side open, so
    // the daemon's port closing and reopening never hangs the line up.
    watcher_ = ::open(name, O_RDONLY | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (watcher_ < 0) {
      fail("open of the slave", errno);
    }
    // Data written to the master goes through the slave's line discipline: that is the termios
    // that must be raw (echo would send every byte back into the master's read queue).
    make_raw(watcher_, "tcsetattr on the slave");
    make_raw(master_, "tcsetattr on the master");
    const int flags = ::fcntl(master_, F_GETFL);
    if (flags < 0 || ::fcntl(master_, F_SETFL, flags | O_NONBLOCK) != 0) {
      fail("fcntl O_NONBLOCK", errno);
    }
  } catch (...) {
    if (watcher_ >= 0) {
      ::close(watcher_);
    }
    ::close(master_);
    throw;
  }
}

PseudoTerminal::~PseudoTerminal() {
  if (watcher_ >= 0) {
    ::close(watcher_);
  }
  if (master_ >= 0) {
    ::close(master_);
  }
}

std::size_t PseudoTerminal::write_all(const std::uint8_t* data, std::size_t size,
                                      int max_retries) noexcept {
  std::size_t done = 0;
  int retries = 0;
  while (done < size) {
    const ssize_t n = ::write(master_, data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) {
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      break;  // the line is broken: drop the rest
    }
    if (retries >= max_retries) {
      break;
    }
    ++retries;
    ++counters_.write_retries;
    pollfd pfd{master_, POLLOUT, 0};
    ::poll(&pfd, 1, 10);
  }
  counters_.bytes_written += done;
  counters_.bytes_dropped += size - done;
  return done;
}

std::size_t PseudoTerminal::readable() const noexcept {
  int n = 0;
  if (::ioctl(watcher_, FIONREAD, &n) != 0 || n < 0) {
    return 0;
  }
  return static_cast<std::size_t>(n);
}

bool PseudoTerminal::wait_readable(std::size_t bytes, int timeout_ms) noexcept {
  const std::int64_t deadline = now_ms() + (timeout_ms > 0 ? timeout_ms : 0);
  for (;;) {
    const std::size_t have = readable();
    if (have >= bytes) {
      return true;
    }
    const std::int64_t left = deadline - now_ms();
    if (left <= 0) {
      ++counters_.wait_timeouts;
      return false;
    }
    if (have == 0) {
      pollfd pfd{watcher_, POLLIN, 0};
      ::poll(&pfd, 1, static_cast<int>(left));  // wakes on the first delivered byte
    } else {
      ::sched_yield();  // part delivered: the rest follows in the same flush work
    }
  }
}

}  // namespace adpilot::hal::linux_
