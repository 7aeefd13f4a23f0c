// Reading a whole file of bounded size from an open descriptor, for the configuration and the
// gain file: never more than limit + 1 bytes (so /dev/zero or a file that grows while it is read
// cannot exhaust memory, and "more than limit" is visible), EINTR retried. Private to
// src/runtime.
#pragma once

#include <cstddef>
#include <string>

namespace adpilot::runtime::detail {

struct BoundedRead {
  std::string text;         // what was read, at most limit + 1 bytes
  int error = 0;            // errno of a failed read(2), else 0
  bool over_limit = false;  // more than limit bytes were there (text holds limit + 1)
};

// Reads fd to EOF or to limit + 1 bytes. The buffer starts at size_hint + 1 (the size fstat
// reported, plus one byte to see EOF) and doubles only while the file keeps growing, so a 5 KB
// file costs a 5 KB buffer whatever the limit.
BoundedRead read_bounded(int fd, std::size_t size_hint, std::size_t limit);

}  // namespace adpilot::runtime::detail
