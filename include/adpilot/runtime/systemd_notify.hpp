// systemd service notifications for adpilotd (Type=notify, WatchdogSec=): READY=1, STATUS=...,
// WATCHDOG=1 and STOPPING=1 through libsystemd's sd_notify(3), and the watchdog timeout from
// sd_watchdog_enabled(3). Without $NOTIFY_SOCKET (run by hand, tests) every call is a no-op that
// returns 0, so the daemon calls them unconditionally.
//
// Cost (libsystemd 245 and 252, src/libsystemd/sd-daemon/sd-daemon.c): each notification reads
// $NOTIFY_SOCKET, opens an AF_UNIX datagram socket, sendmsg()s the text and closes it; no heap
// allocation (only alloca for credentials when uid != euid). The strings for READY/WATCHDOG/
// STOPPING are literals; STATUS is formatted into a fixed member buffer, not sd_notifyf (which
// vasprintf()s). The socket is blocking: if the receiver stops draining its queue, sendmsg()
// waits. systemd (PID 1) drains its notify socket, so this only matters for test receivers.
#pragma once

#include <cstddef>
#include <cstdint>

namespace adpilot::runtime {

class SystemdNotifier {
 public:
  // Capacity of the STATUS= datagram, including "STATUS=" and the terminating NUL; longer
  // status texts are truncated. systemctl status shows one line, so this is plenty.
  static constexpr std::size_t kStatusCapacity = 256;

  // Reads $WATCHDOG_USEC / $WATCHDOG_PID once through sd_watchdog_enabled(). Set-up time.
  // Throws std::runtime_error when $WATCHDOG_USEC or $WATCHDOG_PID is set but malformed
  // (systemd never does that; a hand-made environment might).
  SystemdNotifier();

  // True when $NOTIFY_SOCKET is set now, i.e. the notifications go somewhere.
  static bool socket_configured();

  // WatchdogSec= of the unit in microseconds, 0 when there is no watchdog for this process
  // ($WATCHDOG_USEC unset, or $WATCHDOG_PID names another process).
  std::uint64_t watchdog_timeout_us() const { return watchdog_timeout_us_; }
  // How often to send WATCHDOG=1: half the timeout, as sd_watchdog_enabled(3) recommends;
  // 0 when there is no watchdog.
  std::uint64_t watchdog_ping_interval_us() const { return watchdog_timeout_us_ / 2; }

  // Each returns what sd_notify() returns: > 0 sent, 0 no $NOTIFY_SOCKET (nothing done),
  // < 0 a negative errno (socket or sendmsg failure). Never throws.
  //
  // "READY=1": start-up finished (devices open, outputs neutral, first sample in).
  int ready();
  // "WATCHDOG=1". RT-safe (no allocation, a literal string; three system calls): call it from
  // the control loop when the loop is healthy, at least every watchdog_ping_interval_us().
  int watchdog();
  // The loop's rate-limited ping: sends WATCHDOG=1 when there is a watchdog and at least
  // watchdog_timeout_us() / 4 has passed since the last ping sent here (the first call always
  // sends), so a 50-200 Hz loop pings at about 4 per timeout instead of every tick (one ping
  // costs a socket, a sendmsg and a close: ~60 us on the loaded CI machine). `now_us` is
  // CLOCK_MONOTONIC in microseconds (the loop timer's clock). Returns 0 when nothing was due or
  // there is no watchdog, otherwise what watchdog() returned. RT-safe (no allocation).
  int watchdog_if_due(std::int64_t now_us);

  // "STOPPING=1": orderly shutdown has begun.
  int stopping();
  // "STATUS=<printf text>", formatted into the fixed buffer (no heap allocation for ordinary
  // conversions; truncated to kStatusCapacity). Not thread-safe: one caller thread at a time.
  int status(const char* format, ...) __attribute__((format(printf, 2, 3)));

  // The last STATUS= datagram built by status() (for logs and tests).
  const char* last_status() const { return status_buffer_; }

 private:
  std::uint64_t watchdog_timeout_us_ = 0;
  bool pinged_ = false;
  std::int64_t last_ping_us_ = 0;
  char status_buffer_[kStatusCapacity] = {};
};

}  // namespace adpilot::runtime
