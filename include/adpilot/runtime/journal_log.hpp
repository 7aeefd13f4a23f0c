// The daemon's log for the journal: every line gets a syslog priority, so `journalctl -u
// adpilotd -p warning` shows every fault, refusal and revert. On a stream connected to journald
// a line that starts with "<N>" is stored with priority N (sd-daemon(3)); systemd tells the
// service which stream that is through $JOURNAL_STREAM = "<device>:<inode>" of it
// (systemd.exec(5)). The lines are written by spdlog's asynchronous logger from its own thread:
// the caller (the loop among them) only classifies the line and enqueues it; a full queue drops
// the oldest line, it never blocks the caller (counted: dropped()).
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "adpilot/runtime/log_priority.hpp"

namespace adpilot::runtime {

class JournalLog {
 public:
  // Lines of priority `threshold` or more important are written to `fd` (2: stderr), with the
  // "<N>" prefix when `journal_prefix`. Starts the logger's thread.
  JournalLog(LogPriority threshold, bool journal_prefix, int fd = 2);
  ~JournalLog();  // writes what is queued, then stops the thread
  JournalLog(const JournalLog&) = delete;
  JournalLog& operator=(const JournalLog&) = delete;

  void write(const std::string& line);  // classify, filter, enqueue; thread-safe, never blocks
  // Lines lost to a full queue (spdlog ≥ 1.9 counts them; 0 with older ones).
  std::size_t dropped() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace adpilot::runtime
