// adpilotd's loop: devices → controller → PCA9685 and telemetry (see daemon.hpp).
#include "adpilot/runtime/daemon.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::runtime {

namespace {

// K0 (state feedback) or K̃0 at the cruise speed's bin (output feedback) for the gain store;
// the controller keeps its own K̃0 per bin.
std::vector<double> store_k0(const DaemonConfig& c) {
  if (c.control.feedback == ControlConfig::Feedback::kOutput) {
    const std::vector<double>& e = c.control.speed_bin_edges_mps;
    int bin = 0;
    while (static_cast<std::size_t>(bin) + 2 < e.size() &&
           c.control.cruise_speed_mps >= e[static_cast<std::size_t>(bin) + 1]) {
      ++bin;
    }
    const auto k = output_feedback_k0(c, bin);
    return std::vector<double>(k.data(), k.data() + k.size());
  }
  return std::vector<double>(c.control.k0.data(), c.control.k0.data() + 4);
}

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr int kMaxSerialReadsPerTick = 16;

std::int8_t manoeuvre_code(safety::Phase phase, bool engaged) noexcept {
  using V = adpilot::vehicle_state_t;
  if (!engaged) {
    return V::MANOEUVRE_STOP;
  }
  switch (phase) {
    case safety::Phase::kKeepLane:
    case safety::Phase::kWaitForGap:
      return V::MANOEUVRE_KEEP;
    case safety::Phase::kChangeLane:
      return V::MANOEUVRE_CHANGE;
    case safety::Phase::kAbort:
      return V::MANOEUVRE_ABORT;
    case safety::Phase::kFollowLane:
      return V::MANOEUVRE_FOLLOW;
  }
  return V::MANOEUVRE_STOP;
}

std::int8_t result_code(const BinStatus& st) noexcept {
  using A = adpilot::adp_status_t;
  if (!st.has_result) {
    return A::RESULT_NONE;
  }
  switch (st.last_status) {
    case adp::LearnStatus::kOk:
      return A::RESULT_OK;
    case adp::LearnStatus::kInsufficientExcitation:
      return A::RESULT_INSUFFICIENT_EXCITATION;
    case adp::LearnStatus::kNotStabilising:
      return A::RESULT_NOT_STABILISING;
    case adp::LearnStatus::kNumericalFailure:
      return A::RESULT_NUMERICAL_FAILURE;
  }
  return A::RESULT_NONE;
}

const char* request_name(int r) {
  return safety::to_string(static_cast<safety::Request>(r));
}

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

}  // namespace

std::string to_string(const DaemonEvent& e) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  os << "tick " << e.tick << ": ";
  using K = DaemonEvent::Kind;
  switch (e.kind) {
    case K::kStarted:
      os << "started in lane " << e.a;
      break;
    case K::kPwmReady:
      os << "PCA9685 ready: prescale " << e.a << ", " << e.value[0] << " Hz";
      break;
    case K::kEngaged:
      os << (e.a != 0 ? "engaged (autonomous)" : "disengaged: outputs neutral");
      break;
    case K::kFaultRaised:
      os << "FAULT " << faults_text(static_cast<std::uint32_t>(e.a)) << ": outputs neutral";
      break;
    case K::kFaultCleared:
      os << "fault cleared: " << faults_text(static_cast<std::uint32_t>(e.a));
      break;
    case K::kManoeuvre:
      os << "manoeuvre " << safety::to_string(static_cast<safety::Phase>(e.b)) << " -> "
         << safety::to_string(static_cast<safety::Phase>(e.a)) << ", target lane " << e.d;
      if (static_cast<safety::Phase>(e.a) == safety::Phase::kAbort) {
        os << " (abort: " << safety::to_string(static_cast<safety::AbortReason>(e.c)) << ")";
      }
      break;
    case K::kRequest:
      os << "request " << request_name(e.a) << ": "
         << safety::to_string(static_cast<safety::RequestOutcome>(e.b));
      break;
    case K::kLearned: {
      os.precision(6);
      os << "learning in speed bin " << e.a << ": "
         << adp::to_string(static_cast<adp::LearnStatus>(e.b)) << ", " << e.d << " iterations, "
         << (e.n == 4 ? "K" : "K~ (on z)") << " = [";
      for (int i = 0; i < e.n && i < kMaxGainSize; ++i) {
        os << (i > 0 ? ", " : "") << e.value[static_cast<std::size_t>(i)];
      }
      os << "] " << (e.c != 0 ? "accepted" : "rejected") << " (" << e.text << ")";
      break;
    }
    case K::kPlatoon:
      os.precision(4);
      if (e.a == 0) {
        os << "platoon: not following (" << e.text << ")";
      } else if (e.b == 0) {
        os << "platoon: following the leader, distance " << e.value[0] << " m (spacing d "
           << e.value[1] << " m), speed command " << e.value[2] << " m/s";
      } else {
        os << "platoon: FAULT " << e.text << ": braking (distance " << e.value[0]
           << " m, speed command " << e.value[2] << " m/s)";
      }
      break;
    case K::kDepth:
      os << (e.a == 2 ? "EMERGENCY STOP: obstacle ahead in the new lane"
                      : "depth: obstacle ahead, left lane clear: requesting a change left")
         << " (centre " << e.value[0] << " m, left " << e.value[1] << " m, right " << e.value[2]
         << " m)";
      break;
    case K::kGainsSaved:
      os << "gains saved (" << e.a << " learned bins)";
      break;
    case K::kGainsSaveFailed:
      os << "gain save failed: " << e.text;
      break;
    case K::kStopping:
      os << "stopping (exit code " << e.a << "): " << e.text;
      break;
  }
  return os.str();
}

// --- Marvelmind samples → estimator -------------------------------------------------------------

class Daemon::Sink final : public drivers::marvelmind::Sink {
 public:
  explicit Sink(Daemon& d) : d_(d) {}
  void on_position(const drivers::marvelmind::PositionSample& s) override {
    estimation::PositionFix fix;
    const std::int64_t latency_us = static_cast<std::int64_t>(s.latency_ms) * 1000;
    fix.utime_us = d_.position_time_.map(s.device_time_us, s.receive_utime_us - latency_us);
    fix.x_m = s.x_m;
    fix.y_m = s.y_m;
    fix.valid = drivers::marvelmind::is_fix(s);
    d_.controller_->add_fix(fix);
    ++d_.counters_.fixes;
  }
  void on_imu_raw(const drivers::marvelmind::ImuRawSample& s) override {
    estimation::ImuSample imu;
    imu.utime_us = d_.imu_time_.map(s.device_time_us, s.receive_utime_us);
    imu.yaw_rate_radps = s.gyro_radps[2];
    imu.yaw_rate_valid = s.gyro_valid;
    imu.accel_forward_mps2 = s.accel_mps2[0];
    imu.accel_valid = false;  // the hedgehog's mounting on the car decides; off by default
    d_.controller_->add_imu(imu);
    ++d_.counters_.imu_samples;
  }

 private:
  Daemon& d_;
};

// --- set-up ---------------------------------------------------------------------------------

Daemon::Daemon(const DaemonConfig& config, Bridge& bridge, telemetry::Telemetry* telemetry,
               ServiceNotifier* notifier)
    : config_(config),
      bridge_(bridge),
      telemetry_(telemetry),
      notifier_(notifier != nullptr ? notifier : &null_notifier_),
      gains_(active_gains_path(config), config.control.speed_bin_edges_mps, store_k0(config)),
      pca_(bridge.i2c(), config.pwm.chip),
      parser_([&config] {
        drivers::marvelmind::ParserConfig p;
        if (config.devices.hedgehog_address != 0) {
          p.hedgehog_address = config.devices.hedgehog_address;
        }
        return p;
      }()),
      timer_(bridge.clock(),
             static_cast<std::int64_t>(std::llround(config.control.sample_time_s * 1e9))),
      neighbour_tracks_(config.safety.manoeuvre.gap),
      saver_gains_(active_gains_path(config), config.control.speed_bin_edges_mps,
                   store_k0(config)) {
  gain_cleanup_ = gains_.remove_orphan_temp_files().message;  // before the saver thread starts
  gain_load_ = gains_.load();
  saver_gains_.load();
  controller_ = std::make_unique<Controller>(config_, gains_);
  sink_ = std::make_unique<Sink>(*this);
}

Daemon::~Daemon() {
  stop_threads();
}

void Daemon::stop_threads() {
  threads_stop_.store(true);
  wake_.notify_all();
  if (logger_.joinable()) {
    logger_.join();
  }
  if (saver_.joinable()) {
    saver_.join();
  }
}

// --- helper threads --------------------------------------------------------------------------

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
      log_(to_string(e));
    }
    if (stopping) {
      return;
    }
    std::unique_lock<std::mutex> lock(wake_mutex_);
    wake_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

void Daemon::saver_main() {
  for (;;) {
    const bool stopping = threads_stop_.load();
    Mailbox m;
    {
      std::lock_guard<std::mutex> lock(mailbox_mutex_);
      m = mailbox_;
      mailbox_.full = false;
    }
    if (m.full) {
      saver_gains_.set_learned(m.bin, m.k.data(), saver_gains_.gain_size());
      const std::string error = saver_gains_.save();
      if (error.empty()) {
        ++counters_.gains_saved;
        log_("gains saved to " + saver_gains_.path());
      } else {
        ++counters_.gain_save_failures;
        log_("gain save FAILED (the previous file is intact): " + error);
      }
      continue;  // look at the mailbox again before sleeping
    }
    if (stopping) {
      return;
    }
    std::unique_lock<std::mutex> lock(wake_mutex_);
    wake_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

// --- per-tick I/O ----------------------------------------------------------------------------

void Daemon::read_serial(std::int64_t now_us) noexcept {
  hal::ByteStream& serial = bridge_.serial();
  for (int i = 0; i < kMaxSerialReadsPerTick; ++i) {
    const hal::ReadResult r = serial.read(serial_buffer_.data(), serial_buffer_.size(), 0);
    if (r.status == hal::ReadStatus::kData) {
      serial_down_ = false;
      counters_.serial_bytes += r.bytes;
      parser_.feed(serial_buffer_.data(), r.bytes, now_us, *sink_);
      if (r.bytes < serial_buffer_.size()) {
        break;
      }
      continue;
    }
    if (r.status == hal::ReadStatus::kDisconnected || r.status == hal::ReadStatus::kError ||
        r.status == hal::ReadStatus::kEndOfStream) {
      if (!serial_down_) {
        ++counters_.serial_errors;
        parser_.discard_partial();
      }
      serial_down_ = true;
    }
    break;
  }
}

void Daemon::merge_neighbours(const adpilot::neighbours_t& m) noexcept {
  ++counters_.neighbour_messages;
  // V2V (a car reporting itself) and roadside lists (everyone a unit sees) merge alike: per
  // sender and vehicle id, and a vehicle left out of a list ages instead of vanishing
  // (safety/neighbour_tracks.hpp).
  std::array<safety::Neighbour, 8> list{};
  const std::size_t count = static_cast<std::size_t>(std::clamp<int>(m.count, 0, 8));
  for (std::size_t j = 0; j < count; ++j) {
    const adpilot::neighbour_t& v = m.vehicles[j];
    list[j].vehicle_id = v.vehicle_id;
    list[j].lane = v.lane;
    list[j].utime_us = v.utime;
    list[j].position_m = v.position_m;
    list[j].speed_mps = v.speed_mps;
  }
  neighbour_tracks_.merge(m.sender_id, m.utime, list.data(), count);
}

void Daemon::drain_inbound(std::int64_t now_epoch_us, std::int64_t now_wall_us,
                           OperatorInput* op) noexcept {
  if (telemetry_ == nullptr) {
    return;
  }
  telemetry::Inbound& in = telemetry_->inbound();
  // Commands first, from their own queue (issue 13 item 7). Freshness is judged on the wall
  // clock now; utimes come back on the loop's epoch timeline (item 2).
  const std::size_t c =
      in.drain(now_epoch_us, now_wall_us, command_batch_.data(), command_batch_.size());
  using C = adpilot::operator_command_t;
  for (std::size_t i = 0; i < c; ++i) {
    ++counters_.commands;
    last_command_us_ = std::max(last_command_us_, command_batch_[i].utime);
    switch (command_batch_[i].command) {
      case C::COMMAND_ENGAGE:
        op->engage = true;
        break;
      case C::COMMAND_DISENGAGE:
      case C::COMMAND_STOP:
        op->disengage = true;
        break;
      case C::COMMAND_LANE_CHANGE_LEFT:
        op->request = safety::Request::kChangeLeft;
        break;
      case C::COMMAND_LANE_CHANGE_RIGHT:
        op->request = safety::Request::kChangeRight;
        break;
      default:
        break;
    }
  }
  const std::size_t n =
      in.drain(now_epoch_us, now_wall_us, neighbour_batch_.data(), neighbour_batch_.size());
  for (std::size_t i = 0; i < n; ++i) {
    merge_neighbours(neighbour_batch_[i]);
  }
  const std::size_t nd =
      in.drain(now_epoch_us, now_wall_us, depth_batch_.data(), depth_batch_.size());
  for (std::size_t i = 0; i < nd; ++i) {  // keep the newest reading
    const adpilot::depth_t& m = depth_batch_[i];
    if (!depth_valid_ || m.utime >= depth_.utime) {
      depth_ = m;
      depth_valid_ = true;
    }
    ++counters_.depth_messages;
  }
  const std::size_t nl =
      in.drain(now_epoch_us, now_wall_us, leader_batch_.data(), leader_batch_.size());
  for (std::size_t i = 0; i < nl; ++i) {  // the newest message of the leader we follow
    const adpilot::leader_t& m = leader_batch_[i];
    if (m.vehicle_id == config_.platoon.leader_id && (!leader_valid_ || m.utime >= leader_.utime)) {
      leader_ = m;
      leader_valid_ = true;
    }
    ++counters_.leader_messages;
  }
}

bool Daemon::write_outputs(const actuation::ActuatorOutput& out) noexcept {
  if (!pca_.ready()) {
    return false;
  }
  const int steer = config_.devices.steering_channel;
  const int throttle = config_.devices.throttle_channel;
  bool ok = true;
  if (throttle == steer + 1 || steer == throttle + 1) {
    // Adjacent channels: one block, so both pulses latch at the same STOP.
    const int first = std::min(steer, throttle);
    const double pulses[2] = {first == steer ? out.steering_pulse_us : out.throttle_pulse_us,
                              first == steer ? out.throttle_pulse_us : out.steering_pulse_us};
    ok = pca_.set_pulses_us(first, pulses, 2).ok();
  } else {
    ok = pca_.set_pulse_us(steer, out.steering_pulse_us).ok() &&
         pca_.set_pulse_us(throttle, out.throttle_pulse_us).ok();
  }
  ++counters_.pwm_writes;
  if (!ok) {
    ++counters_.pwm_write_failures;
  }
  return ok;
}

// --- telemetry -------------------------------------------------------------------------------

void Daemon::fill_telemetry(std::int64_t epoch_us, const Tick& tick) noexcept {
  const ControllerOutput& o = controller_->output();
  const auto tick_no = static_cast<std::int64_t>(counters_.ticks);

  adpilot::vehicle_state_t& s = state_msg_;
  s.utime = epoch_us;
  s.tick = tick_no;
  s.x_m = o.pose.x_m;
  s.y_m = o.pose.y_m;
  s.yaw_rad = o.pose.heading_rad;
  s.speed_mps = o.pose.speed_mps;
  s.yaw_rate_rad_s = o.pose.yaw_rate_radps;
  for (int i = 0; i < 4; ++i) {
    s.lateral_error[i] = o.x(i);
  }
  s.lane_centre_y_m = o.lane_centre_y_m;
  s.current_lane = static_cast<std::int8_t>(o.current_lane);
  s.target_lane = static_cast<std::int8_t>(o.manoeuvre.target_lane);
  s.driving_type =
      static_cast<std::int8_t>(o.actuator.neutral ? 0 : static_cast<int>(o.command.type));
  s.manoeuvre = manoeuvre_code(o.manoeuvre.phase, o.engaged || o.manual);

  adpilot::actuator_command_t& a = actuator_msg_;
  a.utime = epoch_us;
  a.tick = tick_no;
  a.driving_type = s.driving_type;
  a.steering_request_deg = actuation::steering_deg_from_servo_deg(o.command.steering_servo_deg);
  a.steering_deg = actuation::steering_deg_from_servo_deg(o.actuator.steering_servo_deg);
  a.speed_request_mps = o.command.speed_mps;
  a.speed_mps = o.actuator.speed_mps;
  a.steering_pulse_us = static_cast<float>(o.actuator.steering_pulse_us);
  a.throttle_pulse_us = static_cast<float>(o.actuator.throttle_pulse_us);
  a.steering_limited = o.actuator.steering_limited || o.actuator.rate_limited;
  a.speed_limited = o.actuator.speed_limited;
  a.outputs_enabled = !o.actuator.neutral && pca_.ready();

  adpilot::adp_status_t& d = adp_msg_;
  const BinStatus& b = controller_->bin_status(o.speed_bin);
  d.utime = epoch_us;
  d.phase = static_cast<std::int8_t>(b.phase);
  d.samples = b.samples;
  d.rejected_samples = b.rejected_samples;
  d.rank = b.rank.rank;
  d.rank_required = controller_->rank_required();
  d.condition = b.rank.condition;
  d.iteration = b.iterations;
  d.delta_p = b.delta_p;
  const int n = controller_->gain_size();
  d.feedback = controller_->output_feedback() ? adpilot::adp_status_t::FEEDBACK_OUTPUT
                                              : adpilot::adp_status_t::FEEDBACK_STATE;
  d.gain_size = static_cast<std::int8_t>(n);
  for (int i = 0; i < kMaxGainSize; ++i) {
    d.k[i] = i < n ? o.k(0, i) : 0.0;
    for (int j = 0; j < kMaxGainSize; ++j) {
      d.p[i][j] = i < n && j < n ? b.p(i, j) : 0.0;
    }
  }
  d.converged = b.converged;
  d.speed_bin = static_cast<std::int8_t>(o.speed_bin);
  d.speed_bin_mps = o.speed_bin_mps;
  d.result = result_code(b);

  adpilot::gap_status_t& g = gap_msg_;
  const safety::GapStatus& gs = o.manoeuvre.gaps;
  g.utime = epoch_us;
  g.ego_position_m = gs.ego_position_m;
  g.ego_speed_mps = gs.ego_speed_mps;
  g.headway_s = gs.headway_s;
  g.standstill_m = gs.standstill_m;
  for (std::size_t i = 0; i < safety::kSlotCount; ++i) {
    const safety::SlotStatus& slot = gs.slots[i];
    g.present[i] = slot.present();
    g.vehicle_id[i] = slot.present() ? slot.vehicle_id : -1;
    g.position_m[i] = slot.position_m;
    g.speed_mps[i] = slot.speed_mps;
    g.safe_distance_m[i] = slot.safe_distance_m;
    g.margin_m[i] = slot.margin_m;
  }
  g.current_lane = static_cast<std::int8_t>(gs.current_lane);
  g.target_lane = static_cast<std::int8_t>(gs.target_lane);
  g.decision = static_cast<std::int8_t>(o.manoeuvre.phase);
  g.platooning = o.platooning;
  g.leader_id = config_.platoon.leader_id;
  g.leader_distance_m = o.platooning ? o.platoon.distance_m : 0.0;
  g.platoon_spacing_m = o.platooning ? o.platoon.spacing_m : 0.0;
  g.platoon_fault = static_cast<std::int8_t>(o.platooning ? static_cast<int>(o.platoon.fault) : 0);
  g.abort_reason = static_cast<std::int8_t>(o.manoeuvre.abort_reason);

  // Health: the window's period, jitter and compute statistics.
  if (last_wake_ns_ != 0) {
    const double period_us = static_cast<double>(tick.wake_ns - last_wake_ns_) / 1e3;
    period_sum_us_ += period_us;
    period_min_us_ = period_count_ == 0 ? period_us : std::min(period_min_us_, period_us);
    period_max_us_ = period_count_ == 0 ? period_us : std::max(period_max_us_, period_us);
    ++period_count_;
  }
  last_wake_ns_ = tick.wake_ns;
  ++window_ticks_;

  if (telemetry_ != nullptr) {
    telemetry::Publisher& p = telemetry_->publisher();
    p.offer(s);
    p.offer(a);
    p.offer(d);
    p.offer(g);
  }

  const auto window_ns = static_cast<std::int64_t>(1e9 / config_.runtime.health_rate_hz);
  if (tick.wake_ns - health_window_start_ns_ < window_ns) {
    return;
  }
  const LoopHealth lh = timer_.health();
  adpilot::health_t& h = health_msg_;
  h.utime = epoch_us;
  h.tick = tick_no;
  h.window_ticks = window_ticks_;
  h.period_target_us = static_cast<float>(timer_.period_ns() / 1e3);
  h.period_mean_us = static_cast<float>(period_count_ > 0 ? period_sum_us_ / period_count_ : 0.0);
  h.period_min_us = static_cast<float>(period_min_us_);
  h.period_max_us = static_cast<float>(period_max_us_);
  h.wake_jitter_mean_us = static_cast<float>(timer_.jitter().mean_ns() / 1e3);
  h.wake_jitter_max_us = static_cast<float>(lh.jitter.max_ns / 1e3);
  h.compute_mean_us = static_cast<float>(timer_.compute().mean_ns() / 1e3);
  h.compute_p99_us = static_cast<float>(lh.compute.p99_ns / 1e3);
  h.compute_max_us = static_cast<float>(lh.compute.max_ns / 1e3);
  h.overruns_total = static_cast<std::int64_t>(lh.overruns);
  h.overrun_streak = static_cast<std::int32_t>(lh.overrun_streak);
  h.serial_bytes_total = static_cast<std::int64_t>(counters_.serial_bytes);
  h.serial_errors_total = static_cast<std::int64_t>(counters_.serial_errors);
  const drivers::marvelmind::ParserCounters& pc = parser_.counters();
  h.parser_frames_total = static_cast<std::int64_t>(pc.frames_ok);
  h.parser_crc_errors_total = static_cast<std::int64_t>(pc.crc_errors);
  h.parser_resyncs_total = static_cast<std::int64_t>(pc.bytes_skipped);
  h.i2c_writes_total = static_cast<std::int64_t>(pca_.counters().channel_writes);
  h.i2c_retries_total = static_cast<std::int64_t>(bridge_.i2c_retries());
  h.i2c_errors_total = static_cast<std::int64_t>(pca_.counters().failed_writes);
  h.telemetry_dropped_total =
      telemetry_ != nullptr ? static_cast<std::int64_t>(telemetry_->publisher().dropped_total())
                            : 0;
  h.inbound_rejected_total =
      telemetry_ != nullptr ? static_cast<std::int64_t>(telemetry_->inbound().rejected_total()) : 0;
  if (telemetry_ != nullptr) {  // issue 13 items 4, 7, 11
    const telemetry::Inbound& in = telemetry_->inbound();
    h.inbound_unauthenticated_total = static_cast<std::int64_t>(in.unauthenticated_total());
    h.inbound_trailing_total =
        static_cast<std::int64_t>(in.rejected_total(telemetry::Reject::kTrailing));
    h.inbound_rate_limited_total =
        static_cast<std::int64_t>(in.rejected_total(telemetry::Reject::kRateLimited));
    h.inbound_flood_total = static_cast<std::int64_t>(in.flood_total());
    h.inbound_flags = in.flooding() ? adpilot::health_t::INBOUND_FLOOD : 0;
  }
  h.active_faults = static_cast<std::int32_t>(o.active_faults);
  h.fault_count_total = static_cast<std::int32_t>(counters_.fault_activations);
  if (telemetry_ != nullptr) {
    telemetry_->publisher().offer(h);
  }
  // One line for `systemctl status` (formatted into a fixed buffer: no allocation).
  const bool learned = o.k_learned;
  std::snprintf(status_text_.data(), status_text_.size(),
                "%s, lane %d -> %d, %s, speed bin %d %s, faults 0x%x, overruns %lld",
                o.engaged ? "engaged" : (o.manual ? "manual" : "disengaged (neutral)"),
                o.current_lane, o.manoeuvre.target_lane, safety::to_string(o.manoeuvre.phase),
                o.speed_bin, learned ? "learned K" : "K0/fallback",
                static_cast<unsigned>(o.active_faults), static_cast<long long>(lh.overruns));
  notifier_->status(status_text_.data());
  timer_.reset_statistics();
  health_window_start_ns_ = tick.wake_ns;
  period_sum_us_ = 0.0;
  period_count_ = 0;
  window_ticks_ = 0;
}

void Daemon::log_events_of_tick(std::int64_t epoch_us) noexcept {
  const ControllerOutput& o = controller_->output();
  DaemonEvent e;
  e.utime_us = epoch_us;
  e.tick = counters_.ticks;
  if (o.new_faults != 0) {
    ++counters_.fault_activations;
    e.kind = DaemonEvent::Kind::kFaultRaised;
    e.a = static_cast<std::int32_t>(o.new_faults);
    log_event(e);
  }
  if (o.engaged != last_engaged_) {
    e.kind = DaemonEvent::Kind::kEngaged;
    e.a = o.engaged ? 1 : 0;
    log_event(e);
    last_engaged_ = o.engaged;
  }
  if (o.request != safety::Request::kNone) {
    e.kind = DaemonEvent::Kind::kRequest;
    e.a = static_cast<std::int32_t>(o.request);
    e.b = static_cast<std::int32_t>(o.manoeuvre.request_outcome);
    log_event(e);
  }
  if (o.manoeuvre.phase != last_phase_) {
    e.kind = DaemonEvent::Kind::kManoeuvre;
    e.a = static_cast<std::int32_t>(o.manoeuvre.phase);
    e.b = static_cast<std::int32_t>(last_phase_);
    e.c = static_cast<std::int32_t>(o.manoeuvre.abort_reason);
    e.d = o.manoeuvre.target_lane;
    log_event(e);
    last_phase_ = o.manoeuvre.phase;
  }
  if (o.depth_request || (o.emergency_stop && !last_emergency_)) {
    e.kind = DaemonEvent::Kind::kDepth;
    e.a = o.emergency_stop ? 2 : 1;
    e.value = {depth_.centre_m, depth_.left_m, depth_.right_m, 0.0};
    log_event(e);
  }
  last_emergency_ = o.emergency_stop;
  const int platoon_fault = static_cast<int>(o.platoon.fault);
  if (o.platooning != last_platooning_ || (o.platooning && platoon_fault != last_platoon_fault_)) {
    e.kind = DaemonEvent::Kind::kPlatoon;
    e.a = o.platooning ? 1 : 0;
    e.b = platoon_fault;
    e.value = {o.platoon.distance_m, o.platoon.spacing_m, o.platoon.speed_command_mps, 0.0};
    e.text = o.platooning ? o.platoon.reason : o.platoon_reason;
    log_event(e);
  }
  last_platooning_ = o.platooning;
  last_platoon_fault_ = o.platooning ? platoon_fault : 0;
  if (o.learning_event) {
    const BinStatus& b = controller_->bin_status(o.learned_bin);
    e.kind = DaemonEvent::Kind::kLearned;
    e.a = o.learned_bin;
    e.b = static_cast<std::int32_t>(b.last_status);
    e.c = o.gain_accepted ? 1 : 0;
    e.d = b.iterations;
    e.n = controller_->gain_size();
    for (int i = 0; i < e.n; ++i) {
      e.value[static_cast<std::size_t>(i)] = b.k(0, i);
    }
    e.text = b.message;
    log_event(e);
  }
}

// --- the loop --------------------------------------------------------------------------------

DaemonResult Daemon::run(const DaemonOptions& options) {
  log_ = options.log ? options.log : [](const std::string& line) { std::cerr << line << '\n'; };
  threads_stop_.store(false);
  logger_ = std::thread([this] { logger_main(); });
  saver_ = std::thread([this] { saver_main(); });

  MonotonicClock& clock = bridge_.clock();
  DaemonResult result;
  if (!gain_cleanup_.empty()) {
    log_(gain_cleanup_);
  }
  {
    std::string g = gain_load_.message;
    if (gain_load_.status == GainLoadResult::Status::kLoaded) {
      log_("gains loaded from " + gains_.path() + " (" + std::to_string(gain_load_.learned_bins) +
           " learned bins)");
    } else if (gain_load_.status == GainLoadResult::Status::kRejected) {
      log_("gain file IGNORED, using K0: " + g);
    } else {
      log_("no gain file yet (" + gains_.path() +
           "): " + (controller_->output_feedback() ? "K~0" : "K0") + " in every speed bin");
    }
  }

  // PCA9685 bring-up with outputs off, then neutral before anything else.
  const std::int64_t bring_up_start = clock.now_ns();
  while (!pca_.ready()) {
    const std::int64_t now = clock.now_ns();
    if (now - bring_up_start > options.pwm_bring_up_timeout_us * 1000) {
      result.exit_code = 1;
      result.reason = std::string("PCA9685 did not come up within ") +
                      std::to_string(options.pwm_bring_up_timeout_us / 1000) + " ms (state " +
                      drivers::to_string(pca_.state()) + ", I2C errors " +
                      std::to_string(pca_.counters().bus_errors.total) + ", last errno " +
                      std::to_string(pca_.counters().bus_errors.last_error_number) +
                      "): check the bus, the address and the board's power";
      log_(result.reason);
      stop_threads();
      return result;
    }
    pca_.step(now / 1000);
    clock.sleep_until_ns(clock.now_ns() + 1'000'000);
  }
  write_outputs(actuation::Actuator::neutral_output(config_.pwm.actuation));
  {
    DaemonEvent e;
    e.kind = DaemonEvent::Kind::kPwmReady;
    e.a = pca_.prescale();
    e.value[0] = pca_.achieved_frequency_hz();
    log_event(e);
    e.kind = DaemonEvent::Kind::kStarted;
    e.a = config_.lane.start_lane;
    log_event(e);
  }
  notifier_->ready();
  notifier_->status("running");

  const double dt_s = config_.control.sample_time_s;
  Tick tick = timer_.start();
  health_window_start_ns_ = tick.wake_ns;
  int exit_code = 0;
  const char* reason = "stopped";
  for (;;) {
    if (options.stop != nullptr && options.stop->load(std::memory_order_relaxed)) {
      reason = "stop requested (signal)";
      break;
    }
    if (options.max_ticks != 0 && counters_.ticks >= options.max_ticks) {
      reason = "tick limit reached";
      break;
    }
    if (begin_observer_) {
      begin_observer_(*this);
    }
    const std::int64_t now_ns = clock.now_ns();
    const std::int64_t now_us = now_ns / 1000;
    const std::int64_t epoch_us = bridge_.epoch_us(now_ns);

    read_serial(now_us);
    OperatorInput op;
    drain_inbound(epoch_us, bridge_.wall_us(now_ns), &op);
    op.joystick = bridge_.poll_joystick();
    pca_.step(now_us);

    ControllerInput in;
    in.now_us = now_us;
    in.now_epoch_us = epoch_us;
    in.dt_s = dt_s;
    neighbour_tracks_.table(epoch_us, neighbours_);
    in.neighbours = &neighbours_;
    in.op = op;
    std::uint32_t shell = 0;
    if (serial_down_) {
      shell |= fault::kSerial;
    }
    if (pwm_failure_streak_ >= config_.safety.i2c_failure_limit ||
        pca_.state() == drivers::Pca9685State::kLost) {
      shell |= fault::kI2c;
    }
    if (tick.overrun_streak >= static_cast<std::uint32_t>(config_.safety.overrun_streak_limit)) {
      shell |= fault::kOverrunStreak;
    }
    in.shell_faults = shell;
    in.last_command_epoch_us = last_command_us_;
    in.depth_valid = depth_valid_;
    in.depth_utime_us = depth_.utime;
    in.depth_centre_m = depth_.centre_m;
    in.depth_left_m = depth_.left_m;
    in.depth_right_m = depth_.right_m;
    in.leader_valid = leader_valid_;
    in.leader_utime_us = leader_.utime;
    in.leader_lane = leader_.lane;
    in.leader.x_m = leader_.x_m;
    in.leader.y_m = leader_.y_m;
    in.leader.yaw_rad = leader_.yaw_rad;
    in.leader.speed_mps = leader_.speed_mps;
    in.leader.yaw_rate_radps = leader_.yaw_rate_radps;
    in.leader.accel_mps2 = leader_.accel_mps2;
    in.leader.curvature_1pm = leader_.curvature_1pm;
    in.truth_valid = bridge_.true_lateral_state(0.0, &in.truth_x);
    const ControllerOutput& o = controller_->tick(in);

    if (write_outputs(o.actuator)) {
      pwm_failure_streak_ = 0;
      const std::uint16_t counts = pca_.counts_for_pulse_us(o.actuator.steering_pulse_us);
      const double pulse =
          drivers::pca9685::counts_to_pulse_us(counts, pca_.prescale(), pca_.oscillator_hz());
      const double servo =
          actuation::steering_servo_deg_from_pulse(config_.pwm.actuation.steering, pulse);
      controller_->set_applied_steering(actuation::steering_deg_from_servo_deg(servo) * kDegToRad);
    } else {
      ++pwm_failure_streak_;
    }
    if (o.gain_accepted) {
      const auto bin = static_cast<std::size_t>(o.learned_bin);
      unsent_[bin].full = true;
      unsent_[bin].bin = bin;
      for (int i = 0; i < controller_->gain_size(); ++i) {
        unsent_[bin].k[static_cast<std::size_t>(i)] =
            controller_->bin_status(o.learned_bin).k(0, i);
      }
    }
    for (Mailbox& m : unsent_) {  // hand over without ever blocking the loop
      if (m.full && mailbox_mutex_.try_lock()) {
        if (!mailbox_.full) {
          mailbox_ = m;
          m.full = false;
        }
        mailbox_mutex_.unlock();
      }
    }
    ++counters_.ticks;
    log_events_of_tick(epoch_us);
    fill_telemetry(epoch_us, tick);
    // The watchdog proves that the loop is alive — healthy or holding neutral on a fault — not
    // that the sensors are: a sensor outage is the controller's fault to handle (neutral, then
    // hold or exit per safety.on_fault), a stalled loop is systemd's to restart.
    notifier_->watchdog();
    if (observer_) {
      observer_(*this);
    }
    if (config_.safety.on_fault == SafetyConfig::OnFault::kExit && o.active_faults != 0 &&
        controller_->filter().initialised()) {
      exit_code = 3;
      reason = "fault with safety.on_fault: exit";
      break;
    }
    if (!bridge_.after_tick(counters_.ticks)) {
      reason = "simulation finished";
      break;
    }
    tick = timer_.wait_next();
  }

  // Neutral first, whatever the reason.
  notifier_->stopping();
  for (int i = 0; i < options.neutral_ticks_on_exit; ++i) {
    const actuation::ActuatorOutput& n = controller_->hold_neutral(dt_s);
    pca_.step(clock.now_ns() / 1000);
    write_outputs(n);
    if (i + 1 < options.neutral_ticks_on_exit) {
      clock.sleep_until_ns(clock.now_ns() + static_cast<std::int64_t>(dt_s * 1e9));
    }
  }
  DaemonEvent e;
  e.kind = DaemonEvent::Kind::kStopping;
  e.tick = counters_.ticks;
  e.a = exit_code;
  e.text = reason;
  log_event(e);
  stop_threads();
  // Gains accepted in the last ticks that the saver thread had not taken yet.
  bool unsaved = false;
  for (const Mailbox& m : unsent_) {
    if (m.full) {
      saver_gains_.set_learned(m.bin, m.k.data(), saver_gains_.gain_size());
      unsaved = true;
    }
  }
  if (unsaved) {
    const std::string error = saver_gains_.save();
    log_(error.empty() ? "gains saved to " + saver_gains_.path()
                       : "gain save FAILED (the previous file is intact): " + error);
    error.empty() ? ++counters_.gains_saved : ++counters_.gain_save_failures;
  }
  result.exit_code = exit_code;
  result.reason = reason;
  result.ticks = counters_.ticks;
  return result;
}

}  // namespace adpilot::runtime
