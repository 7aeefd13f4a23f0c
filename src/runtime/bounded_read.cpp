// Bounded whole-file reads (see the header).
#include "bounded_read.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>

namespace adpilot::runtime::detail {

BoundedRead read_bounded(int fd, std::size_t size_hint, std::size_t limit) {
  BoundedRead out;
  std::string& text = out.text;
  text.resize(std::min(size_hint, limit) + 1);
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(fd, &text[got], text.size() - got);
    if (n < 0 && errno == EINTR) {
      continue;
    }
    if (n < 0) {
      out.error = errno;
      break;
    }
    if (n == 0) {
      break;
    }
    got += static_cast<std::size_t>(n);
    if (got == text.size() && text.size() <= limit) {
      text.resize(std::min(2 * text.size(), limit + 1));
    }
  }
  text.resize(got);
  out.over_limit = got > limit;
  return out;
}

}  // namespace adpilot::runtime::detail
