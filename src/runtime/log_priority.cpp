// Log priorities of the daemon's lines (runtime/log_priority.hpp).
#include "adpilot/runtime/log_priority.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdlib>

namespace adpilot::runtime {
namespace {

bool contains(std::string_view line, std::string_view what) {
  return line.find(what) != std::string_view::npos;
}

template <std::size_t N>
bool contains_any(std::string_view line, const char* const (&words)[N]) {
  for (const char* w : words) {
    if (contains(line, w)) {
      return true;
    }
  }
  return false;
}

}  // namespace

const char* to_string(LogPriority p) noexcept {
  switch (p) {
    case LogPriority::kError:
      return "error";
    case LogPriority::kWarning:
      return "warning";
    case LogPriority::kNotice:
      return "notice";
    case LogPriority::kInfo:
      return "info";
    case LogPriority::kDebug:
      return "debug";
  }
  return "?";
}

bool parse_log_priority(const std::string& text, LogPriority* out) noexcept {
  for (const LogPriority p : {LogPriority::kError, LogPriority::kWarning, LogPriority::kNotice,
                              LogPriority::kInfo, LogPriority::kDebug}) {
    if (text == to_string(p)) {
      *out = p;
      return true;
    }
  }
  return false;
}

LogPriority classify_log_line(std::string_view line) noexcept {
  static const char* const kError[] = {"FAULT", "FAILED", "fault with", "error"};
  static const char* const kWarning[] = {"warning",  "REVERTED",   "refused",     "rejected",
                                         "breached", "disengaged", "NOT written", "unavailable",
                                         ": not_",   "not learned"};
  static const char* const kNotice[] = {"fault cleared", "engaged",   "accepted", "saved",
                                        "loaded",        "manoeuvre", "stopping", "started"};
  if (contains_any(line, kError)) {
    return LogPriority::kError;
  }
  if (contains_any(line, kWarning)) {
    return LogPriority::kWarning;
  }
  if (contains_any(line, kNotice)) {
    return LogPriority::kNotice;
  }
  return LogPriority::kInfo;
}

bool stream_is_journal(int fd, const char* journal_stream) noexcept {
  if (journal_stream == nullptr) {
    return false;
  }
  char* end = nullptr;
  errno = 0;
  const unsigned long long dev = std::strtoull(journal_stream, &end, 10);
  if (errno != 0 || end == journal_stream || *end != ':') {
    return false;
  }
  const char* ino_text = end + 1;
  const unsigned long long ino = std::strtoull(ino_text, &end, 10);
  if (errno != 0 || end == ino_text || *end != '\0') {
    return false;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    return false;
  }
  return static_cast<unsigned long long>(st.st_dev) == dev &&
         static_cast<unsigned long long>(st.st_ino) == ino;
}

}  // namespace adpilot::runtime
