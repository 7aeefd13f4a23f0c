// Linux serial port as a read-only hal::ByteStream: fully raw 8N1 termios, non-blocking reads with
// poll() timeouts, and reopen with back-off when a USB device disappears and comes back (the
// /dev/serial/by-id symlink reappears). Opened O_RDONLY, so it can never write: any request on the
// Marvelmind port stops its streaming for 5 s (marvelmind.md §1.1).
// Also FileByteStream, a capture file as a ByteStream (adpilot gps --file).
#pragma once

#include <cstdint>
#include <string>

#include "adpilot/hal/byte_stream.hpp"

namespace adpilot::hal::linux_ {

// Monotonic host time in µs (CLOCK_MONOTONIC). Real-time safe.
std::int64_t monotonic_now_us() noexcept;

struct SerialPortConfig {
  // Prefer the stable /dev/serial/by-id/usb-...-if00 name over /dev/ttyACMn, which can change
  // between plug-ins.
  std::string device_path;
  // Line rate, bit/s. USB CDC devices ignore it; a Marvelmind UART defaults to 500000.
  std::uint32_t baud = 115200;
  // Reopen back-off after a disconnect: starts here and doubles up to the maximum, ms.
  int reopen_backoff_initial_ms = 100;
  int reopen_backoff_max_ms = 2000;
  // TIOCEXCL + flock: a second opener (another adpilot, the Dashboard under Wine, a terminal
  // program) fails with EBUSY instead of stealing bytes.
  bool exclusive = true;
  // Injected clock (µs); nullptr = monotonic_now_us.
  std::int64_t (*now_us)() noexcept = nullptr;
};

struct SerialPortCounters {
  std::uint64_t bytes_read = 0;
  std::uint64_t reads_with_data = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t disconnects = 0;      // device vanished / far end closed / EOF
  std::uint64_t reopen_attempts = 0;  // each open() tried after a disconnect
  std::uint64_t reopens = 0;          // successful reopens
  std::uint64_t errors = 0;           // unexpected poll/read errors
};

// True when `baud` is a rate termios can set (4800 … 4000000, the usual steps).
bool baud_supported(std::uint32_t baud) noexcept;

// A sentence for a failed open of `path` with errno `err`: names the owning group (dialout) for
// EACCES, the Dashboard / ModemManager for EBUSY, /dev/serial/by-id for ENOENT. Allocates.
std::string describe_serial_open_error(const std::string& path, int err);

class SerialPort final : public ByteStream {
 public:
  // Opens and configures the port. Throws std::runtime_error with describe_serial_open_error()'s
  // text when the device is missing, not accessible, busy or not a tty, and std::invalid_argument
  // for an unsupported baud rate or back-off. Setup only: not real-time.
  explicit SerialPort(SerialPortConfig config);
  ~SerialPort() override;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  // ByteStream::read. Waits at most timeout_ms. While disconnected it retries open() once per
  // back-off interval (within the timeout) and returns kDisconnected until that succeeds; the
  // first call that notices a vanished device also returns kDisconnected (so the owner can drop a
  // partial frame). No allocation; open()/tcsetattr() only on a reopen attempt.
  ReadResult read(std::uint8_t* data, std::size_t capacity, int timeout_ms) noexcept override;

  bool is_open() const noexcept { return fd_ >= 0; }
  const SerialPortCounters& counters() const noexcept { return counters_; }
  int last_errno() const noexcept { return last_errno_; }  // of the latest failure, 0 if none
  const SerialPortConfig& config() const noexcept { return config_; }

 private:
  int open_and_configure(int* err) noexcept;  // returns fd or -1 with *err set
  void mark_disconnected(std::int64_t now_us, int err) noexcept;
  void try_reopen(std::int64_t now_us) noexcept;
  std::int64_t now() const noexcept;

  SerialPortConfig config_;
  SerialPortCounters counters_;
  int fd_ = -1;
  int last_errno_ = 0;
  int backoff_ms_ = 0;
  std::int64_t next_reopen_us_ = 0;
};

// A capture file read in chunks; kEndOfStream at its end. Throws std::runtime_error when the file
// cannot be opened.
class FileByteStream final : public ByteStream {
 public:
  explicit FileByteStream(const std::string& path);
  ~FileByteStream() override;
  FileByteStream(const FileByteStream&) = delete;
  FileByteStream& operator=(const FileByteStream&) = delete;

  ReadResult read(std::uint8_t* data, std::size_t capacity, int timeout_ms) noexcept override;

 private:
  int fd_ = -1;
};

}  // namespace adpilot::hal::linux_
