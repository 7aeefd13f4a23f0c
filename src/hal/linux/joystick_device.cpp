// Linux js-API joystick: open/identify (JSIOCGVERSION/AXES/BUTTONS/NAME), non-blocking event
// reads, unplug detection from read/poll errors, reopen with back-off.
#include "adpilot/hal/linux/joystick_device.hpp"

#include <fcntl.h>
#include <grp.h>
#include <linux/joystick.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "adpilot/hal/linux/serial_port.hpp"  // monotonic_now_us

namespace adpilot::hal::linux_ {

std::string describe_joystick_open_error(const std::string& path, int err) {
  const std::string quoted = "'" + path + "'";
  switch (err) {
    case ENOENT:
      return "no joystick at " + quoted + ": is it plugged in? (ls /dev/input/js*; jstest " + path +
             ")";
    case EACCES:
    case EPERM: {
      std::string group = "input";
      struct stat st {};
      if (::stat(path.c_str(), &st) == 0) {
        if (const struct group* g = ::getgrgid(st.st_gid)) {
          group = g->gr_name;
        }
      }
      return "permission denied opening " + quoted + " (group '" + group +
             "'): add the user to it (sudo usermod -aG " + group + " $USER, then log in again)";
    }
    case ENOTTY:
      return quoted + " is not a js joystick device (use /dev/input/jsN, not an evdev eventN node)";
    case ERANGE:
      return "the joystick at " + quoted +
             " lacks an axis or button the mapping uses (list them with jstest " + path + ")";
    default:
      return "cannot open joystick " + quoted + ": " + std::strerror(err);
  }
}

JoystickDevice::JoystickDevice(JoystickDeviceConfig config)
    : config_(std::move(config)), mapper_(config_.mapping) {
  if (const std::string problem = config_.mapping.validate(); !problem.empty()) {
    throw std::invalid_argument(problem);
  }
  if (config_.reopen_backoff_initial_ms <= 0 ||
      config_.reopen_backoff_max_ms < config_.reopen_backoff_initial_ms) {
    throw std::invalid_argument("joystick: reopen back-off must be > 0 and max >= initial");
  }
  backoff_ms_ = config_.reopen_backoff_initial_ms;
  int err = 0;
  fd_ = open_device(&err);
  if (fd_ < 0) {
    if (config_.require_present) {
      throw std::runtime_error(describe_joystick_open_error(config_.device_path, err));
    }
    last_errno_ = err;
    next_reopen_us_ = now() + static_cast<std::int64_t>(backoff_ms_) * 1000;
    mapper_.on_disconnect();
  } else {
    mapper_.on_connect();
  }
}

JoystickDevice::~JoystickDevice() {
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

std::int64_t JoystickDevice::now() const noexcept {
  return config_.now_us != nullptr ? config_.now_us() : monotonic_now_us();
}

int JoystickDevice::open_device(int* err) noexcept {
  const int fd = ::open(config_.device_path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *err = errno;
    return -1;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    *err = errno;
    ::close(fd);
    return -1;
  }
  axes_ = buttons_ = 0;
  name_.fill('\0');
  partial_size_ = 0;
  if (S_ISCHR(st.st_mode)) {
    std::uint32_t version = 0;
    std::uint8_t axes = 0, buttons = 0;
    if (::ioctl(fd, JSIOCGVERSION, &version) != 0 || ::ioctl(fd, JSIOCGAXES, &axes) != 0 ||
        ::ioctl(fd, JSIOCGBUTTONS, &buttons) != 0) {
      *err = ENOTTY;
      ::close(fd);
      return -1;
    }
    axes_ = axes;
    buttons_ = buttons;
    if (::ioctl(fd, JSIOCGNAME(static_cast<int>(name_.size()) - 1), name_.data()) < 0) {
      name_.fill('\0');
    }
    const auto& m = config_.mapping;
    if (m.steering_axis >= axes_ || m.throttle_axis >= axes_ || m.manual_button >= buttons_ ||
        m.engage_autonomous_button >= buttons_ || m.reverse_button >= buttons_ ||
        m.estop_button >= buttons_) {
      *err = ERANGE;  // the mapping names an axis/button this device does not have
      ::close(fd);
      return -1;
    }
  } else if (!S_ISFIFO(st.st_mode)) {
    *err = ENOTTY;
    ::close(fd);
    return -1;
  }
  *err = 0;
  return fd;
}

void JoystickDevice::disconnect(int err) noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  last_errno_ = err;
  backoff_ms_ = config_.reopen_backoff_initial_ms;
  next_reopen_us_ = now() + static_cast<std::int64_t>(backoff_ms_) * 1000;
  mapper_.on_disconnect();
}

const JoystickState& JoystickDevice::poll(int timeout_ms) noexcept {
  std::int64_t t = now();
  const std::int64_t deadline =
      t + static_cast<std::int64_t>(timeout_ms < 0 ? 0 : timeout_ms) * 1000;
  while (fd_ < 0) {
    if (t >= next_reopen_us_) {
      ++reopen_attempts_;
      int err = 0;
      fd_ = open_device(&err);
      if (fd_ >= 0) {
        mapper_.on_connect();  // the driver now sends JS_EVENT_INIT events with the current state
        break;
      }
      last_errno_ = err;
      backoff_ms_ = backoff_ms_ * 2 > config_.reopen_backoff_max_ms ? config_.reopen_backoff_max_ms
                                                                    : backoff_ms_ * 2;
      next_reopen_us_ = t + static_cast<std::int64_t>(backoff_ms_) * 1000;
    }
    if (t >= deadline) {
      return mapper_.state();
    }
    const std::int64_t until = next_reopen_us_ < deadline ? next_reopen_us_ : deadline;
    ::poll(nullptr, 0, static_cast<int>((until - t + 999) / 1000));  // bounded by the timeout
    t = now();
  }
  const int remaining_ms = static_cast<int>((deadline - t + 999) / 1000);
  pollfd pfd{fd_, POLLIN, 0};
  if (::poll(&pfd, 1, remaining_ms > 0 ? remaining_ms : 0) <= 0) {
    return mapper_.state();
  }
  if ((pfd.revents & POLLIN) == 0) {
    disconnect((pfd.revents & POLLNVAL) != 0 ? EBADF : ENODEV);
    return mapper_.state();
  }
  std::uint8_t buf[64 * sizeof(js_event)];
  for (;;) {
    std::memcpy(buf, partial_.data(), partial_size_);
    const ssize_t n = ::read(fd_, buf + partial_size_, sizeof buf - partial_size_);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      break;
    }
    if (n <= 0) {
      disconnect(n == 0 ? ENODEV : errno);  // EOF (FIFO writer gone) or ENODEV (unplugged)
      break;
    }
    const std::size_t total = partial_size_ + static_cast<std::size_t>(n);
    const std::int64_t rx_us = now();
    std::size_t off = 0;
    for (; off + sizeof(js_event) <= total; off += sizeof(js_event)) {
      js_event raw{};
      std::memcpy(&raw, buf + off, sizeof raw);
      JoystickEvent e;
      const std::uint8_t type = raw.type & static_cast<std::uint8_t>(~JS_EVENT_INIT);
      if (type != JS_EVENT_AXIS && type != JS_EVENT_BUTTON) {
        continue;
      }
      e.kind = type == JS_EVENT_AXIS ? JoystickEvent::Kind::kAxis : JoystickEvent::Kind::kButton;
      e.number = raw.number;
      e.value = raw.value;
      e.initial = (raw.type & JS_EVENT_INIT) != 0;
      mapper_.apply(e, rx_us);
    }
    partial_size_ = total - off;
    std::memcpy(partial_.data(), buf + off, partial_size_);
  }
  return mapper_.state();
}

}  // namespace adpilot::hal::linux_
