// The daemon's log for the journal (runtime/journal_log.hpp).
#include "adpilot/runtime/journal_log.hpp"

#include <spdlog/async.h>
#include <spdlog/async_logger.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/version.h>
#include <unistd.h>

#include <cerrno>
#include <mutex>

namespace adpilot::runtime {
namespace {

// Writes each message's text and a newline to a file descriptor, whole lines at a time.
class FdSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit FdSink(int fd) : fd_(fd) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    std::string line(msg.payload.data(), msg.payload.size());
    line += '\n';
    const char* p = line.data();
    std::size_t left = line.size();
    while (left > 0) {
      const ssize_t n = ::write(fd_, p, left);
      if (n < 0 && errno == EINTR) {
        continue;
      }
      if (n <= 0) {
        return;  // nowhere to write it: the daemon goes on
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
  }
  void flush_() override {}

 private:
  int fd_;
};

}  // namespace

struct JournalLog::Impl {
  LogPriority threshold = LogPriority::kInfo;
  bool prefix = false;
  std::shared_ptr<spdlog::details::thread_pool> pool;
  std::shared_ptr<spdlog::async_logger> logger;
};

JournalLog::JournalLog(LogPriority threshold, bool journal_prefix, int fd)
    : impl_(std::make_unique<Impl>()) {
  impl_->threshold = threshold;
  impl_->prefix = journal_prefix;
  // 1024 queued lines, one thread; a full queue overwrites the oldest (never blocks the loop).
  impl_->pool = std::make_shared<spdlog::details::thread_pool>(1024, 1);
  impl_->logger =
      std::make_shared<spdlog::async_logger>("adpilotd", std::make_shared<FdSink>(fd), impl_->pool,
                                             spdlog::async_overflow_policy::overrun_oldest);
  impl_->logger->set_level(spdlog::level::trace);  // filtered in write()
}

JournalLog::~JournalLog() {
  // The pool's destructor queues its stop behind every line already queued and joins the thread.
  impl_->logger.reset();
  impl_->pool.reset();
}

void JournalLog::write(const std::string& line) {
  const LogPriority p = classify_log_line(line);
  if (static_cast<int>(p) > static_cast<int>(impl_->threshold)) {
    return;
  }
  if (impl_->prefix) {
    impl_->logger->info("<{}>{}", static_cast<int>(p), line);
  } else {
    impl_->logger->info("{}", line);
  }
}

std::size_t JournalLog::dropped() const noexcept {
#if SPDLOG_VERSION >= 10900
  return impl_->pool->overrun_counter();
#else
  return 0;
#endif
}

}  // namespace adpilot::runtime
