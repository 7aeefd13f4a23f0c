// systemd notifications (sd_notify / sd_watchdog_enabled) for adpilotd; see systemd_notify.hpp.
#include "adpilot/runtime/systemd_notify.hpp"

#include <systemd/sd-daemon.h>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

namespace adpilot::runtime {

namespace {
constexpr char kStatusPrefix[] = "STATUS=";
constexpr std::size_t kStatusPrefixLength = sizeof(kStatusPrefix) - 1;
}  // namespace

SystemdNotifier::SystemdNotifier() {
  std::uint64_t usec = 0;
  // unset_environment = 0: libsystemd reads $NOTIFY_SOCKET on every sd_notify() call.
  const int r = sd_watchdog_enabled(0, &usec);
  if (r < 0) {
    const char* value = std::getenv("WATCHDOG_USEC");
    const char* pid = std::getenv("WATCHDOG_PID");
    throw std::runtime_error(std::string("systemd watchdog: invalid environment WATCHDOG_USEC='") +
                             (value != nullptr ? value : "") + "' WATCHDOG_PID='" +
                             (pid != nullptr ? pid : "") + "': " + std::strerror(-r));
  }
  watchdog_timeout_us_ = r > 0 ? usec : 0;
  std::memcpy(status_buffer_, kStatusPrefix, kStatusPrefixLength + 1);
}

bool SystemdNotifier::socket_configured() {
  return std::getenv("NOTIFY_SOCKET") != nullptr;
}

int SystemdNotifier::ready() {
  return sd_notify(0, "READY=1");
}

int SystemdNotifier::watchdog() {
  return sd_notify(0, "WATCHDOG=1");
}

int SystemdNotifier::watchdog_if_due(std::int64_t now_us) {
  if (watchdog_timeout_us_ == 0) {
    return 0;
  }
  const auto gap_us = static_cast<std::int64_t>(watchdog_timeout_us_ / 4);
  if (pinged_ && now_us - last_ping_us_ < gap_us) {
    return 0;
  }
  const int r = watchdog();
  if (r > 0) {  // a failed ping is retried on the next tick
    pinged_ = true;
    last_ping_us_ = now_us;
  }
  return r;
}

int SystemdNotifier::stopping() {
  return sd_notify(0, "STOPPING=1");
}

int SystemdNotifier::status(const char* format, ...) {
  char* text = status_buffer_ + kStatusPrefixLength;
  const std::size_t room = kStatusCapacity - kStatusPrefixLength;
  va_list args;
  va_start(args, format);
  const int n = std::vsnprintf(text, room, format, args);
  va_end(args);
  if (n < 0) {
    text[0] = '\0';  // encoding error: send an empty status rather than garbage
  }
  // vsnprintf truncates and NUL-terminates by itself when the text is longer than `room`.
  return sd_notify(0, status_buffer_);
}

}  // namespace adpilot::runtime
