// Raw learning windows (ident/raw_window.hpp) from the daemon: the loop hands a completed window
// to the saver thread without blocking or allocating; the saver thread writes it atomically
// (temp file, fsync, rename) as one CSV file per learning attempt in windows_dir(config); with
// control.learn_from: window it first learns from it (ident::learn_from_window) and posts the
// result back to the loop.
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "adpilot/adp/output_feedback_design.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/gain_store.hpp"
#include "adpilot/runtime/raw_window_file.hpp"
#include "adpilot/runtime/window_learning_config.hpp"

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
    // Learning from states has counted this attempt already; from the window it is still open.
    window_info_.attempt = o.learning_event ? st.attempts : st.attempts + 1;
    window_info_.accepted = o.gain_accepted;
    window_info_.awaited = !o.learning_event;  // the bin waits for learn_from_window()
    window_awaited_ = window_info_.awaited;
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
      {"tick", std::to_string(info.tick)},
      {"k0", numbers(config_.control.k0.data(), 4)},
      {"sample_time_s", numbers(&config_.control.sample_time_s, 1)},
      {"sigma_fix_m", numbers(&config_.estimator.position_std_m, 1)},
      {"sigma_gyro_radps", numbers(&config_.estimator.yaw_rate_std_radps, 1)},
      {"ticks", std::to_string(w.ticks())},
      {"dropped_samples", std::to_string(w.dropped())},
      {"software_version", ADPILOT_VERSION}};
  ident::RawWindow window = to_raw_window(w, std::move(meta));
  // What the attempt's learning said: Algorithm 2 in the loop (states) or the helper's result
  // from this window, computed first because the loop waits for it (the file can wait).
  const std::string result = info.awaited    ? learn_from_window(window, info)
                             : info.accepted ? std::string("accepted")
                                             : std::string("refused");
  std::string one_line = result;  // a metadata value is one line
  std::replace(one_line.begin(), one_line.end(), '\n', ' ');
  window.metadata.emplace_back("learning", one_line);
  if (::mkdir(windows_dir_.c_str(), 0750) != 0 && errno != EEXIST) {
    ++saver_counters_.window_write_failures;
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
    ++saver_counters_.window_write_failures;
    emit("learning window NOT written: " + error);
    return true;
  }
  ++saver_counters_.windows_written;
  emit("learning window written to " + path + " (" + std::to_string(window.u.size()) + " ticks, " +
       std::to_string(window.y.size()) + " fixes, " + std::to_string(window.r.size()) +
       " gyro samples" +
       (w.dropped() > 0 ? ", " + std::to_string(w.dropped()) + " samples dropped" : "") + ")");
  return true;
}

// A gain loaded from the gain file comes without the model it was identified with; the window
// that gave it has that model (learning issue, item 5: the observer of x2 and x4). For each
// learned bin the newest windows of that bin (at most kMaxTried) are learned from again — the
// helper's code, so bit for bit its result — and the first whose K is exactly the loaded gain
// gives the bin its model. A window of another gain (a refused attempt, a breached trial, another
// configuration) never matches. Start-up only (allocates, reads files).
void Daemon::restore_bin_models() {
  constexpr int kMaxTried = 8;
  if (controller_->output_feedback() || gain_load_.status != GainLoadResult::Status::kLoaded ||
      config_.control.learn_from != ControlConfig::LearnFrom::kWindow) {
    return;
  }
  std::vector<std::string> names;
  if (DIR* d = ::opendir(windows_dir_.c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string name = e->d_name;
      if (name.rfind("window-", 0) == 0 && name.size() > 4 &&
          name.compare(name.size() - 4, 4, ".csv") == 0) {
        names.push_back(name);
      }
    }
    ::closedir(d);
  }
  std::sort(names.rbegin(), names.rend());  // newest first: the names start with the UTC time
  for (int bin = 0; bin < controller_->bin_count(); ++bin) {
    const auto b = static_cast<std::size_t>(bin);
    if (!store_.is_learned(b)) {
      continue;
    }
    const std::vector<double>& loaded = store_.gain_for_bin(b);
    const std::string tag = "-bin" + std::to_string(bin) + "-attempt";
    int tried = 0;
    std::string found;
    for (const std::string& name : names) {
      if (name.find(tag) == std::string::npos || tried >= kMaxTried) {
        continue;
      }
      ++tried;
      try {
        const ident::RawWindow w = read_raw_window_file(windows_dir_ + "/" + name);
        const ident::WindowLearningResult res =
            ident::learn_from_window(w, window_learning_config(config_, &w));
        bool same = res.ok() && loaded.size() == 4;
        for (std::size_t i = 0; same && i < 4; ++i) {
          same = res.k(static_cast<Eigen::Index>(i)) == loaded[i];
        }
        if (same) {
          if (res.servo) {
            controller_->install_servo_model(bin, res.servo_f, res.servo_g,
                                             res.ident.params.speed_mps);
          } else {
            controller_->install_model(bin, res.identified.a, res.identified.b,
                                       res.ident.params.speed_mps);
          }
          std::ostringstream o;
          o.precision(6);
          o << "speed bin " << bin << ": identified model restored from " << name;
          for (const ident::ParameterEstimate& p : res.ident.parameters) {
            o << " (" << ident::to_string(p.which) << " = " << p.value << ")";
          }
          o << ": x2 and x4 from its observer";
          found = o.str();
          break;
        }
      } catch (const std::exception&) {
        continue;  // unreadable or not a window: not this gain's
      }
    }
    model_restore_log_.push_back(
        !found.empty()
            ? found
            : "speed bin " + std::to_string(bin) + ": no window of its learned gain in " +
                  windows_dir_ + " (" + std::to_string(tried) +
                  " tried): x2 and x4 from the kinematic estimate until it learns again");
  }
}

std::string Daemon::learn_from_window(const ident::RawWindow& window, const WindowInfo& info) {
  control::WindowResult r;
  r.bin = info.bin;
  r.attempt = info.attempt;
  std::string reason;
  try {
    ident::WindowLearningConfig c = window_learning_config(config_, &window);
    if (controller_->output_feedback()) {
      // Output feedback's cost is yᵀQ_y y with y = (x1, x3) (Algorithm 4): Q = CᵀQ_yC.
      c.q(1, 1) = 0.0;
      c.q(3, 3) = 0.0;
    }
    const ident::WindowLearningResult res = ident::learn_from_window(window, c);
    // Output feedback's K̃ = K·Θ needs a 4-state model: with the servo in the fit it is refused.
    const bool servo_output = res.ok() && res.servo && controller_->output_feedback();
    r.ok = res.ok() && !servo_output;
    r.identified_rho = res.rho_closed_loop;
    r.iterations = res.learner_iterations;
    r.model_valid = r.ok;
    r.a_id = res.identified.a;
    r.b_id = res.identified.b;
    r.model_servo = res.servo;
    r.f_id = res.servo_f;
    r.g_id = res.servo_g;
    r.model_speed_mps = res.ident.params.speed_mps;
    if (controller_->output_feedback()) {
      // K̃ = K·Θ of eq. (25) on the identified model: the same control law as K where the
      // identified model is right (Algorithm 4 on smoothed outputs would need the outputs'
      // history model the fit already gives).
      const Eigen::MatrixXd theta =
          adp::lateral_output_feedback_theta(res.identified.a, res.identified.b);
      r.k = control::ScheduleGain(res.k * theta);
    } else {
      r.k = control::ScheduleGain(res.k);
    }
    std::ostringstream o;
    o.precision(6);
    o << "window learning in speed bin " << info.bin << " (attempt " << info.attempt
      << "): " << res.reason();
    for (const ident::ParameterEstimate& p : res.ident.parameters) {
      o << ", " << ident::to_string(p.which) << " = " << p.value << " +- " << p.std_error;
    }
    if (res.servo) {
      o << ", gain spread " << 100.0 * res.gain_spread << " %";
    } else if (!res.servo_dropped.empty()) {
      o << " (without the servo's lag: " << res.servo_dropped << ")";
    }
    if (res.ok()) {
      o << ", K = [" << res.k << "], rho(A_id - B_id K) = " << res.rho_closed_loop;
    } else if (!res.message.empty()) {
      o << " (" << res.message << ")";
    }
    reason = res.ok() ? "accepted" : res.reason() + (res.message.empty() ? "" : ": " + res.message);
    if (servo_output) {
      reason =
          "output feedback has no form for the model with the servo (control.identify "
          "with tau): use feedback: state or identify without tau";
      o << "; refused: " << reason;
    }
    emit(o.str());
  } catch (const std::exception& e) {
    r.ok = false;
    reason = std::string("window learning failed: ") + e.what();
    emit(reason);
  }
  {
    const std::lock_guard<std::mutex> lock(window_mutex_);
    result_mailbox_.full = true;
    result_mailbox_.result = r;
    std::snprintf(result_mailbox_.reason.data(), result_mailbox_.reason.size(), "%s",
                  reason.c_str());
  }
  result_ready_.notify_all();
  return reason;
}

void Daemon::wait_for_window_result() {
  std::unique_lock<std::mutex> lock(window_mutex_);
  result_ready_.wait_for(lock, std::chrono::seconds(120),
                         [this] { return result_mailbox_.full || threads_stop_.load(); });
}

const control::WindowResult* Daemon::take_window_result() noexcept {
  if (!window_mutex_.try_lock()) {
    return nullptr;  // the next tick takes it
  }
  const bool full = result_mailbox_.full;
  if (full) {
    window_result_ = result_mailbox_;
    result_mailbox_.full = false;
  }
  window_mutex_.unlock();
  if (!full) {
    return nullptr;
  }
  window_result_.result.reason = window_result_.reason.data();
  return &window_result_.result;
}

}  // namespace adpilot::runtime
