// Linux serial port (termios, poll, reopen with back-off) and capture-file byte streams.
#include "adpilot/hal/linux/serial_port.hpp"

#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>

namespace adpilot::hal::linux_ {
namespace {

struct BaudEntry {
  std::uint32_t baud;
  speed_t speed;
};

constexpr BaudEntry kBauds[] = {
    {4800, B4800},       {9600, B9600},       {19200, B19200},     {38400, B38400},
    {57600, B57600},     {115200, B115200},   {230400, B230400},   {460800, B460800},
    {500000, B500000},   {576000, B576000},   {921600, B921600},   {1000000, B1000000},
    {1500000, B1500000}, {2000000, B2000000}, {3000000, B3000000}, {4000000, B4000000},
};

bool speed_for(std::uint32_t baud, speed_t* speed) noexcept {
  for (const auto& e : kBauds) {
    if (e.baud == baud) {
      *speed = e.speed;
      return true;
    }
  }
  return false;
}

// Errors that mean "the device is gone" rather than a bug.
bool is_disconnect_errno(int err) noexcept {
  return err == EIO || err == ENODEV || err == ENXIO || err == EBADF || err == ENOENT;
}

std::string group_of(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return "dialout";
  }
  if (const struct group* g = ::getgrgid(st.st_gid)) {
    return g->gr_name;
  }
  return "gid " + std::to_string(st.st_gid);
}

}  // namespace

std::int64_t monotonic_now_us() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000 + ts.tv_nsec / 1000;
}

bool baud_supported(std::uint32_t baud) noexcept {
  speed_t s{};
  return speed_for(baud, &s);
}

std::string describe_serial_open_error(const std::string& path, int err) {
  const std::string quoted = "'" + path + "'";
  switch (err) {
    case ENOENT:
      return "no such device " + quoted +
             ": is the Marvelmind plugged in? Its stable name is under /dev/serial/by-id/ "
             "(ls -l /dev/serial/by-id)";
    case EACCES:
    case EPERM: {
      const std::string group = group_of(path);
      return "permission denied opening " + quoted + " (owned by group '" + group +
             "'): add the user to that group (sudo usermod -aG " + group +
             " $USER, then log in again) or run the service with SupplementaryGroups=" + group;
    }
    case EBUSY:
    case EWOULDBLOCK:
      return quoted +
             " is in use by another process: close the Marvelmind Dashboard or any other "
             "reader (only one process may own the port) and make sure ModemManager ignores it";
    case ENOTTY:
      return quoted + " is not a serial (tty) device (for a recorded capture use --file)";
    case ENXIO:
    case ENODEV:
    case EIO:
      return "device " + quoted + " is present but not responding (unplugged during open?)";
    default:
      return "cannot open " + quoted + ": " + std::strerror(err);
  }
}

SerialPort::SerialPort(SerialPortConfig config) : config_(std::move(config)) {
  if (config_.device_path.empty()) {
    throw std::invalid_argument("serial port: no device path given");
  }
  if (!baud_supported(config_.baud)) {
    throw std::invalid_argument("serial port: unsupported baud rate " +
                                std::to_string(config_.baud) +
                                " (use 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, "
                                "500000, 921600, ...)");
  }
  if (config_.reopen_backoff_initial_ms <= 0 ||
      config_.reopen_backoff_max_ms < config_.reopen_backoff_initial_ms) {
    throw std::invalid_argument("serial port: reopen back-off must be > 0 and max >= initial");
  }
  int err = 0;
  fd_ = open_and_configure(&err);
  if (fd_ < 0) {
    throw std::runtime_error(describe_serial_open_error(config_.device_path, err));
  }
  backoff_ms_ = config_.reopen_backoff_initial_ms;
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

std::int64_t SerialPort::now() const noexcept {
  return config_.now_us != nullptr ? config_.now_us() : monotonic_now_us();
}

int SerialPort::open_and_configure(int* err) noexcept {
  // O_RDONLY: the kernel itself guarantees we never write to the device.
  const int fd = ::open(config_.device_path.c_str(), O_RDONLY | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *err = errno;
    return -1;
  }
  auto fail = [&](int e) {
    *err = e;
    ::close(fd);
    return -1;
  };
  if (!::isatty(fd)) {
    return fail(ENOTTY);
  }
  if (config_.exclusive) {
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      return fail(errno == EWOULDBLOCK ? EBUSY : errno);
    }
    if (::ioctl(fd, TIOCEXCL) != 0) {
      return fail(errno);
    }
  }
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    return fail(errno);
  }
  // Fully raw (cfmakeraw): no CR/LF translation, no ISTRIP/BRKINT/PARMRK, no echo, no signals —
  // 0x0D / 0x0A / 0x03 are ordinary payload bytes (marvelmind.md §3 pitfall 2).
  ::cfmakeraw(&tio);
  tio.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY | IGNBRK | IGNPAR | INPCK);
  tio.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | CSTOPB | CRTSCTS | HUPCL);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;  // 8N1, ignore modem lines, enable the receiver
  tio.c_cc[VMIN] = 0;                   // non-blocking: poll() does the waiting
  tio.c_cc[VTIME] = 0;
  speed_t speed{};
  speed_for(config_.baud, &speed);
  if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0) {
    return fail(errno);
  }
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    return fail(errno);
  }
  // tcsetattr succeeds if any change applied: read back the settings that matter.
  termios check{};
  if (::tcgetattr(fd, &check) != 0) {
    return fail(errno);
  }
  if ((check.c_lflag & (ICANON | ECHO | ISIG)) != 0 ||
      (check.c_iflag & (ICRNL | INLCR | IGNCR)) != 0 || (check.c_cflag & CSIZE) != CS8) {
    return fail(EINVAL);
  }
  ::tcflush(fd, TCIFLUSH);  // drop bytes queued before we owned the port (no output involved)
  *err = 0;
  return fd;
}

void SerialPort::mark_disconnected(std::int64_t now_us, int err) noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  ++counters_.disconnects;
  last_errno_ = err;
  backoff_ms_ = config_.reopen_backoff_initial_ms;
  next_reopen_us_ = now_us + static_cast<std::int64_t>(backoff_ms_) * 1000;
}

void SerialPort::try_reopen(std::int64_t now_us) noexcept {
  ++counters_.reopen_attempts;
  int err = 0;
  fd_ = open_and_configure(&err);
  if (fd_ >= 0) {
    ++counters_.reopens;
    backoff_ms_ = config_.reopen_backoff_initial_ms;
    return;
  }
  last_errno_ = err;
  backoff_ms_ = backoff_ms_ * 2 > config_.reopen_backoff_max_ms ? config_.reopen_backoff_max_ms
                                                                : backoff_ms_ * 2;
  next_reopen_us_ = now_us + static_cast<std::int64_t>(backoff_ms_) * 1000;
}

ReadResult SerialPort::read(std::uint8_t* data, std::size_t capacity, int timeout_ms) noexcept {
  std::int64_t t = now();
  const std::int64_t deadline =
      t + static_cast<std::int64_t>(timeout_ms < 0 ? 0 : timeout_ms) * 1000;
  if (fd_ < 0) {
    for (;;) {
      if (t >= next_reopen_us_) {
        try_reopen(t);
        if (fd_ >= 0) {
          break;
        }
      }
      if (t >= deadline) {
        return {ReadStatus::kDisconnected, 0, last_errno_};
      }
      const std::int64_t until = next_reopen_us_ < deadline ? next_reopen_us_ : deadline;
      const int wait_ms = static_cast<int>((until - t + 999) / 1000);
      ::poll(nullptr, 0, wait_ms);  // wait for the next attempt, bounded by the caller's timeout
      t = now();
    }
  }
  pollfd pfd{fd_, POLLIN, 0};
  const int wait_ms = static_cast<int>((deadline - t + 999) / 1000);
  const int ready = ::poll(&pfd, 1, wait_ms > 0 ? wait_ms : 0);
  if (ready == 0) {
    ++counters_.timeouts;
    return {ReadStatus::kTimeout, 0, 0};
  }
  if (ready < 0) {
    if (errno == EINTR) {
      ++counters_.timeouts;
      return {ReadStatus::kTimeout, 0, 0};
    }
    ++counters_.errors;
    last_errno_ = errno;
    return {ReadStatus::kError, 0, last_errno_};
  }
  if ((pfd.revents & POLLIN) != 0) {
    const ssize_t n = ::read(fd_, data, capacity);
    if (n > 0) {
      counters_.bytes_read += static_cast<std::uint64_t>(n);
      ++counters_.reads_with_data;
      return {ReadStatus::kData, static_cast<std::size_t>(n), 0};
    }
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      ++counters_.timeouts;
      return {ReadStatus::kTimeout, 0, 0};
    }
    const int err = n == 0 ? ENODEV : errno;  // EOF on a tty = hang-up
    if (n < 0 && !is_disconnect_errno(err)) {
      ++counters_.errors;
      last_errno_ = err;
      return {ReadStatus::kError, 0, err};
    }
    mark_disconnected(now(), err);
    return {ReadStatus::kDisconnected, 0, err};
  }
  // POLLHUP / POLLERR / POLLNVAL without data: the device went away.
  mark_disconnected(now(), (pfd.revents & POLLNVAL) != 0 ? EBADF : EIO);
  return {ReadStatus::kDisconnected, 0, last_errno_};
}

FileByteStream::FileByteStream(const std::string& path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) {
    const int err = errno;
    throw std::runtime_error("cannot open capture file '" + path + "': " + std::strerror(err));
  }
}

FileByteStream::~FileByteStream() {
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

ReadResult FileByteStream::read(std::uint8_t* data, std::size_t capacity, int) noexcept {
  for (;;) {
    const ssize_t n = ::read(fd_, data, capacity);
    if (n > 0) {
      return {ReadStatus::kData, static_cast<std::size_t>(n), 0};
    }
    if (n == 0) {
      return {ReadStatus::kEndOfStream, 0, 0};
    }
    if (errno != EINTR) {
      return {ReadStatus::kError, 0, errno};
    }
  }
}

}  // namespace adpilot::hal::linux_
