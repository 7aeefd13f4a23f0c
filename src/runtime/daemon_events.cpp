// The daemon's event log (daemon.hpp): the decision and fault lines, queued on the loop thread
// without allocating and written by the logger thread.
#include <chrono>
#include <sstream>

#include "adpilot/runtime/daemon.hpp"

namespace adpilot::runtime {

namespace {

std::string faults_text(std::uint32_t bits) {
  // Bits 8 and 128 are retired (controller.hpp, namespace fault).
  static const char* const names[] = {
      "position stale",      "i2c",    "non-finite",      "(retired)",
      "overrun streak",      "serial", "command timeout", "(retired)",
      "implausible position"};
  std::string s;
  for (int i = 0; i < 9; ++i) {
    if ((bits & (1u << i)) != 0) {
      if (!s.empty()) {
        s += ", ";
      }
      s += names[i];
    }
  }
  return s.empty() ? "none" : s;
}

// A learning event: the learner's result, or the end of the guarded trial of its gain.
void learned_text(std::ostringstream& os, const DaemonEvent& e) {
  os.precision(6);
  os << "learning in speed bin " << e.bin << ": ";
  if (!e.trial_ended) {
    os << adp::to_string(e.learn_status) << ", " << e.iterations << " iterations, ";
  }
  os << (e.n == 4 ? "K" : "K~ (on z)") << " = [";
  for (int i = 0; i < e.n && i < control::kMaxGainSize; ++i) {
    os << (i > 0 ? ", " : "") << e.value[static_cast<std::size_t>(i)];
  }
  os << "] "
     << (e.accepted        ? "accepted"
         : e.trial_started ? "on trial"
         : e.trial_ended   ? "REVERTED to the previous gain"
                           : "rejected")
     << " (" << e.text << ")";
}

}  // namespace

std::string to_string(const DaemonEvent& e) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  os << "tick " << e.tick << ": ";
  using K = DaemonEvent::Kind;
  switch (e.kind) {
    case K::kStarted:
      os << "started in lane " << e.lane;
      break;
    case K::kPwmReady:
      os << "PCA9685 ready: prescale " << e.prescale << ", " << e.frequency_hz << " Hz";
      break;
    case K::kEngaged:
      os << (e.engaged ? "engaged (autonomous)" : "disengaged: outputs neutral");
      break;
    case K::kEngageRefused:
      os << "ENGAGE refused: " << faults_text(e.fault_bits)
         << " active (every fault must clear first; the ENGAGE is not remembered)";
      break;
    case K::kFaultRaised:
      os << "FAULT " << faults_text(e.fault_bits) << ": outputs neutral";
      break;
    case K::kFaultCleared:
      os << "fault cleared: " << faults_text(e.fault_bits);
      break;
    case K::kManoeuvre:
      os << "manoeuvre " << safety::to_string(e.previous_phase) << " -> "
         << safety::to_string(e.phase) << ", target lane " << e.lane;
      if (e.phase == safety::Phase::kAbort) {
        os << " (abort: " << safety::to_string(e.abort_reason) << ")";
      }
      break;
    case K::kRequest:
      os << "request " << safety::to_string(e.request) << ": " << safety::to_string(e.outcome);
      break;
    case K::kLearned:
      learned_text(os, e);
      break;
    case K::kPlatoon:
      os.precision(4);
      if (!e.platooning) {
        os << "platoon: not following (" << e.text << ")";
      } else if (e.platoon_fault == follow::PlatoonFault::kNone) {
        os << "platoon: following the leader, distance " << e.value[0] << " m (spacing d "
           << e.value[1] << " m), speed command " << e.value[2] << " m/s";
      } else {
        os << "platoon: FAULT " << e.text << ": braking (distance " << e.value[0]
           << " m, speed command " << e.value[2] << " m/s)";
      }
      break;
    case K::kDepth:
      os << (e.emergency_stop ? "EMERGENCY STOP: obstacle ahead in the new lane"
                              : "depth: obstacle ahead, left lane clear: requesting a change left")
         << " (centre " << e.value[0] << " m, left " << e.value[1] << " m, right " << e.value[2]
         << " m)";
      break;
    case K::kGainsSaved:
      os << "gains saved (" << e.learned_bins << " learned bins)";
      break;
    case K::kGainsSaveFailed:
      os << "gain save failed: " << e.text;
      break;
    case K::kStopping:
      os << "stopping (exit code " << e.exit_code << "): " << e.text;
      break;
  }
  return os.str();
}

void Daemon::log_event(const DaemonEvent& e) noexcept {
  if (!events_.push(e)) {
    ++counters_.events_dropped;
  }
}

void Daemon::logger_main() {
  DaemonEvent e;
  for (;;) {
    const bool stopping = threads_stop_.load();
    while (events_.pop(e)) {
      emit(to_string(e));
    }
    if (stopping) {
      return;
    }
    std::unique_lock<std::mutex> lock(wake_mutex_);
    wake_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

void Daemon::log_events_of_tick(std::int64_t epoch_us) noexcept {
  const control::ControllerOutput& o = controller_->output();
  DaemonEvent e;
  e.utime_us = epoch_us;
  e.tick = counters_.ticks;
  if (o.new_faults != 0) {
    ++counters_.fault_activations;
    e.kind = DaemonEvent::Kind::kFaultRaised;
    e.fault_bits = o.new_faults;
    log_event(e);
  }
  if (o.engage_refused_faults != 0) {
    e.kind = DaemonEvent::Kind::kEngageRefused;
    e.fault_bits = o.engage_refused_faults;
    log_event(e);
  }
  if (o.engaged != last_engaged_) {
    e.kind = DaemonEvent::Kind::kEngaged;
    e.engaged = o.engaged;
    log_event(e);
    last_engaged_ = o.engaged;
  }
  if (o.request != safety::Request::kNone) {
    e.kind = DaemonEvent::Kind::kRequest;
    e.request = o.request;
    e.outcome = o.manoeuvre.request_outcome;
    log_event(e);
  }
  if (o.manoeuvre.phase != last_phase_) {
    e.kind = DaemonEvent::Kind::kManoeuvre;
    e.phase = o.manoeuvre.phase;
    e.previous_phase = last_phase_;
    e.abort_reason = o.manoeuvre.abort_reason;
    e.lane = o.manoeuvre.target_lane;
    log_event(e);
    last_phase_ = o.manoeuvre.phase;
  }
  if (o.depth_request || (o.emergency_stop && !last_emergency_)) {
    e.kind = DaemonEvent::Kind::kDepth;
    e.emergency_stop = o.emergency_stop;
    const control::DepthReading& depth = inputs_.controller.depth;
    e.value = {depth.centre_m, depth.left_m, depth.right_m, 0.0};
    log_event(e);
  }
  last_emergency_ = o.emergency_stop;
  const int platoon_fault = static_cast<int>(o.platoon.fault);
  if (o.platooning != last_platooning_ || (o.platooning && platoon_fault != last_platoon_fault_)) {
    e.kind = DaemonEvent::Kind::kPlatoon;
    e.platooning = o.platooning;
    e.platoon_fault = o.platoon.fault;
    e.value = {o.platoon.distance_m, o.platoon.spacing_m, o.platoon.speed_command_mps, 0.0};
    e.text = o.platooning ? o.platoon.reason : o.platoon_reason;
    log_event(e);
  }
  last_platooning_ = o.platooning;
  last_platoon_fault_ = o.platooning ? platoon_fault : 0;
  if (o.learning_event) {
    const control::BinStatus& b = controller_->bin_status(o.learned_bin);
    e.kind = DaemonEvent::Kind::kLearned;
    e.bin = o.learned_bin;
    e.learn_status = b.last_status;
    e.accepted = o.gain_accepted;
    e.trial_started = o.trial_started;
    e.trial_ended = o.trial_ended;
    e.iterations = b.iterations;
    e.n = controller_->gain_size();
    for (int i = 0; i < e.n; ++i) {
      e.value[static_cast<std::size_t>(i)] = b.k(0, i);
    }
    e.text = b.message;
    log_event(e);
  }
}

}  // namespace adpilot::runtime
