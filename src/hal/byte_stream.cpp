// Names of byte-stream read outcomes, for logs and the bench CLIs.
#include "adpilot/hal/byte_stream.hpp"

namespace adpilot::hal {

const char* to_string(ReadStatus status) noexcept {
  switch (status) {
    case ReadStatus::kData:
      return "data";
    case ReadStatus::kTimeout:
      return "timeout";
    case ReadStatus::kDisconnected:
      return "disconnected";
    case ReadStatus::kEndOfStream:
      return "end of stream";
    case ReadStatus::kError:
      return "error";
  }
  return "unknown";
}

}  // namespace adpilot::hal
