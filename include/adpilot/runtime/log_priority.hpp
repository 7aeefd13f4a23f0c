// Log priorities of the daemon's lines (syslog(3)'s numbers, which journald stores), what each
// line's wording says it is, and whether a stream is the journal's (runtime/journal_log.hpp
// writes the lines). No logging library here: the configuration reader uses it too.
#pragma once

#include <string>
#include <string_view>

namespace adpilot::runtime {

// syslog(3)'s numbers, which are journald's.
enum class LogPriority : int { kError = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

const char* to_string(LogPriority p) noexcept;  // "error", "warning", "notice", "info", "debug"
bool parse_log_priority(const std::string& text, LogPriority* out) noexcept;

// The priority of one of the daemon's lines, from its fixed wording (first match):
//   error:   "FAULT", "FAILED", "fault with" (safety.on_fault: exit), "error"
//   warning: "warning", "REVERTED", "refused", "rejected", "breached", "disengaged",
//            "NOT written", "unavailable", "not_"/"not learned" refusal reasons
//   notice:  "fault cleared", "engaged", "accepted", "saved", "loaded", "manoeuvre",
//            "stopping", "started"
//   info:    everything else.
LogPriority classify_log_line(std::string_view line) noexcept;

// Whether `fd` is the stream $JOURNAL_STREAM names ("<device>:<inode>", decimal): fstat(fd)
// has that st_dev and st_ino. False for a null or malformed value.
bool stream_is_journal(int fd, const char* journal_stream) noexcept;

}  // namespace adpilot::runtime
