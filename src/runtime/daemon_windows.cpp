// Raw learning windows (ident/raw_window.hpp) from the daemon: the loop hands a completed window
// to the saver thread without blocking or allocating; the saver thread writes it atomically
// (temp file, fsync, rename) as one CSV file per learning attempt in windows_dir(config).
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/gain_store.hpp"
#include "adpilot/runtime/raw_window_file.hpp"

#ifndef ADPILOT_VERSION
#error "ADPILOT_VERSION is defined by src/runtime/CMakeLists.txt"
#endif

namespace adpilot::runtime {

namespace {

std::string numbers(const double* v, int n) {
  std::ostringstream o;
  o.precision(17);
  for (int i = 0; i < n; ++i) {
    o << (i > 0 ? "," : "") << v[i];
  }
  return o.str();
}

}  // namespace

void Daemon::hand_over_window(const control::ControllerOutput& o) noexcept {
  if (!window_mutex_.try_lock()) {
    ++counters_.windows_dropped;
    return;
  }
  if (window_full_ || !window_mailbox_.copy_from(controller_->window())) {
    ++counters_.windows_dropped;  // the writer is still busy with the previous window
  } else {
    window_full_ = true;
    const control::BinStatus& st = controller_->bin_status(o.learned_bin);
    window_info_.bin = o.learned_bin;
    window_info_.attempt = st.attempts;
    window_info_.accepted = o.gain_accepted;
    window_info_.tick = counters_.ticks;
  }
  window_mutex_.unlock();
  wake_.notify_all();
}

bool Daemon::write_pending_window() {
  WindowInfo info;
  {
    const std::lock_guard<std::mutex> lock(window_mutex_);
    if (!window_full_) {
      return false;
    }
    window_scratch_.copy_from(window_mailbox_);
    info = window_info_;
    window_full_ = false;
  }
  const control::WindowRecorder& w = window_scratch_;
  std::vector<std::pair<std::string, std::string>> meta = {
      {"vehicle", config_.source_path},
      {"speed_bin", std::to_string(info.bin)},
      {"attempt", std::to_string(info.attempt)},
      {"accepted", info.accepted ? "true" : "false"},
      {"tick", std::to_string(info.tick)},
      {"k0", numbers(config_.control.k0.data(), 4)},
      {"sample_time_s", numbers(&config_.control.sample_time_s, 1)},
      {"sigma_fix_m", numbers(&config_.estimator.position_std_m, 1)},
      {"sigma_gyro_radps", numbers(&config_.estimator.yaw_rate_std_radps, 1)},
      {"ticks", std::to_string(w.ticks())},
      {"dropped_samples", std::to_string(w.dropped())},
      {"software_version", ADPILOT_VERSION}};
  const ident::RawWindow window = to_raw_window(w, std::move(meta));
  if (::mkdir(windows_dir_.c_str(), 0750) != 0 && errno != EEXIST) {
    ++counters_.window_write_failures;
    emit("learning window NOT written: cannot create " + windows_dir_ + ": " +
         std::strerror(errno));
    return true;
  }
  // One name per run and attempt: the UTC time of the write and the process id keep the windows
  // of earlier runs (and of another daemon sharing the directory) from being replaced.
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  ::gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  char name[128];
  std::snprintf(name, sizeof name, "/window-%s-p%ld-bin%d-attempt%d.csv", stamp,
                static_cast<long>(::getpid()), info.bin, info.attempt);
  const std::string path = windows_dir_ + name;
  PosixFileOps ops;
  const std::string error = write_file_atomically(path, ident::format_raw_window(window), ops);
  if (!error.empty()) {
    ++counters_.window_write_failures;
    emit("learning window NOT written: " + error);
    return true;
  }
  ++counters_.windows_written;
  emit("learning window written to " + path + " (" + std::to_string(window.u.size()) + " ticks, " +
       std::to_string(window.y.size()) + " fixes, " + std::to_string(window.r.size()) +
       " gyro samples" +
       (w.dropped() > 0 ? ", " + std::to_string(w.dropped()) + " samples dropped" : "") + ")");
  return true;
}

}  // namespace adpilot::runtime
