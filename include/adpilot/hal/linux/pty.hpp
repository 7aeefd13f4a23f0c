// A pseudo-terminal whose master side the simulator writes Marvelmind bytes into, while the
// daemon opens the slave path with the real SerialPort (real termios, poll, read) as if it were
// the hedgehog's /dev/ttyACM0. Bytes written to the master reach the slave's input queue
// asynchronously (the kernel's flip-buffer work), so wait_readable() lets the writer wait until
// they have arrived: it watches a second slave descriptor opened here, before the daemon's
// SerialPort sets TIOCEXCL (which would refuse later opens), and never reads from it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace adpilot::hal::linux_ {

struct PtyCounters {
  std::uint64_t bytes_written = 0;
  std::uint64_t write_retries = 0;  // EAGAIN waits (the flip buffer was full)
  std::uint64_t bytes_dropped = 0;  // not written after the bounded retries
  std::uint64_t wait_timeouts = 0;  // wait_readable() calls that ran out of time
};

class PseudoTerminal {
 public:
  // posix_openpt / grantpt / unlockpt / ptsname; opens the watcher slave descriptor and puts the
  // line into raw mode (no echo, no CR/LF translation, 8 bit). Throws std::runtime_error with the
  // failing call and errno text. Setup only.
  PseudoTerminal();
  ~PseudoTerminal();
  PseudoTerminal(const PseudoTerminal&) = delete;
  PseudoTerminal& operator=(const PseudoTerminal&) = delete;

  // The slave device (/dev/pts/N) for hal::linux_::SerialPort.
  const std::string& slave_path() const noexcept { return slave_path_; }
  int master_fd() const noexcept { return master_; }

  // Writes all `size` bytes to the non-blocking master. When the kernel's buffer is full it waits
  // for POLLOUT (≤ 10 ms each) at most `max_retries` times, then drops the rest (counted).
  // Returns the bytes written. No allocation; RT-safe apart from the bounded waits.
  std::size_t write_all(const std::uint8_t* data, std::size_t size, int max_retries = 50) noexcept;

  // Bytes in the slave's input queue now (ioctl FIONREAD on the watcher). RT-safe.
  std::size_t readable() const noexcept;

  // Waits until at least `bytes` are readable on the slave, at most timeout_ms (CLOCK_MONOTONIC).
  // An event wait: poll() on the watcher (n_tty's poll also flushes pending flip-buffer work).
  // poll is level-triggered on "any byte", so once part of the bytes is there it yields and
  // re-checks until the rest (normally in the same kernel work item) has arrived. Returns false
  // on timeout (counted). Never reads the bytes.
  bool wait_readable(std::size_t bytes, int timeout_ms) noexcept;

  const PtyCounters& counters() const noexcept { return counters_; }

 private:
  int master_ = -1;
  int watcher_ = -1;  // second slave descriptor, O_RDONLY, never read
  std::string slave_path_;
  PtyCounters counters_;
};

}  // namespace adpilot::hal::linux_
