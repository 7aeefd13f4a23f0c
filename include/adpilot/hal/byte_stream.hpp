// A read-only source of bytes (a serial port, a capture file, a scripted fake): the one narrow
// primitive the Marvelmind parser's owner reads through, so the same code runs on the car, in the
// simulator and in tests.
#pragma once

#include <cstddef>
#include <cstdint>

namespace adpilot::hal {

// What one read() did.
enum class ReadStatus : std::uint8_t {
  kData,          // one or more bytes were read
  kTimeout,       // no byte arrived within the timeout (not an error)
  kDisconnected,  // the device is gone (unplugged, far end closed); the stream may come back
  kEndOfStream,   // a finite source (a capture file) is exhausted; it will not come back
  kError,         // an unexpected OS error; see error_number
};

struct ReadResult {
  ReadStatus status = ReadStatus::kTimeout;
  std::size_t bytes = 0;  // bytes stored into the caller's buffer (0 unless kData)
  int error_number = 0;   // errno of the failure for kDisconnected / kError, else 0
};

const char* to_string(ReadStatus status) noexcept;

class ByteStream {
 public:
  virtual ~ByteStream() = default;

  // Reads up to `capacity` bytes into `data`, waiting at most `timeout_ms` milliseconds (0 = do
  // not wait) for the first byte. Never blocks longer than the timeout, never throws, never
  // allocates: safe to call from the control loop with timeout 0.
  virtual ReadResult read(std::uint8_t* data, std::size_t capacity, int timeout_ms) noexcept = 0;
};

}  // namespace adpilot::hal
