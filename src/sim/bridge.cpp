// The simulator's bridge, part 1: simulation clock, world stepping between the daemon's ticks,
// Marvelmind frames into a pty, delivery waits and pacing. The scripted world (neighbours,
// obstacle, leader and their LCM messages) is bridge_world.cpp.
#include "adpilot/sim/bridge.hpp"

#include <lcm/lcm.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <lcm/lcm-cpp.hpp>
#include <stdexcept>
#include <string>

#include "adpilot/actuation/actuator.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/sim/marvelmind_encoder.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/telemetry.hpp"

using adpilot::math::kPi;

namespace adpilot::sim {
namespace {

constexpr double kStandardGravityMps2 = 9.80665;
// The TRX-4's mechanical steering stop (actuator.hpp: |servo − 90| limit <= 30, stop at 35).
constexpr double kMechanicalStopDeg = 35.0;
// n_tty's input buffer (N_TTY_BUF_SIZE 4096, one byte kept free): more cannot be readable.
constexpr std::size_t kTtyQueueCapacity = 4095;
constexpr std::size_t kSerialBufferBytes = 8192;
constexpr std::size_t kMaxNeighbours = 8;  // neighbours_t::vehicles

std::int64_t wall_ns(clockid_t id) noexcept {
  timespec ts{};
  ::clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void require(bool ok, const std::string& message) {
  if (!ok) {
    throw std::invalid_argument("simulator: " + message);
  }
}

const runtime::SimConfig& checked_sim(const runtime::DaemonConfig& c) {
  require(c.sim.has_value(), "the configuration has no sim: section");
  return *c.sim;
}

// The bridge's set-up checks (the configuration reader checks ranges too; the bridge can be
// built from a configuration assembled in code). Throws std::invalid_argument.
void check_setup(const runtime::DaemonConfig& config, const runtime::SimConfig& sim,
                 const SimBridgeOptions& options) {
  const double ts = config.control.sample_time_s;
  require(ts > 0.0, "control.sample_time_s must be > 0");
  require(sim.physics_step_s > 0.0 && sim.physics_step_s <= ts * (1.0 + 1e-12),
          "sim.physics_step_s must be in (0, control.sample_time_s]");
  require(sim.position_rate_hz > 0.0 && sim.position_rate_hz <= 1000.0,
          "sim.position_rate_hz must be in (0, 1000]");
  require(sim.imu_rate_hz >= 0.0 && sim.imu_rate_hz <= 10000.0,
          "sim.imu_rate_hz must be in [0, 10000] (0 = no IMU frames)");
  require(sim.position_latency_s >= 0.0 && sim.position_latency_s <= 1.0,
          "sim.position_latency_s must be in [0, 1]");
  require(sim.position_noise_m >= 0.0 && sim.gyro_noise_radps >= 0.0,
          "sim noise levels must be >= 0");
  require(sim.duration_s > 0.0, "sim.duration_s must be > 0");
  require(sim.neighbours.size() <= kMaxNeighbours, "at most 8 scripted neighbours");
  require(sim.neighbours.empty() || sim.neighbour_rate_hz > 0.0,
          "sim.neighbour_rate_hz must be > 0 with scripted neighbours");
  require(config.lane.start_lane >= 0 && config.lane.start_lane < config.lane.count,
          "lane.start_lane must be in [0, lane.count)");
  const auto& d = config.devices;
  require(d.steering_channel >= 0 && d.steering_channel < 16 && d.throttle_channel >= 0 &&
              d.throttle_channel < 16 && d.steering_channel != d.throttle_channel,
          "devices.steering_channel / throttle_channel must be distinct channels 0..15");
  require(options.realtime_factor >= 0.0, "realtime factor must be >= 0");
  const auto& limits = config.telemetry.limits;
  auto known = [](const std::vector<std::int32_t>& ids, std::int32_t id) {
    return std::find(ids.begin(), ids.end(), id) != ids.end();
  };
  for (const runtime::ScriptedNeighbour& n : sim.neighbours) {
    const std::string who = "neighbour " + std::to_string(n.vehicle_id);
    require(known(limits.known_vehicle_ids, n.vehicle_id),
            who + " is not in telemetry.limits.known_vehicle_ids: the daemon would reject it");
    require(n.lane >= 0 && n.lane < limits.lane_count && n.lane < config.lane.count,
            who + ": lane outside [0, lane.count)");
    for (std::size_t i = 1; i < n.speed_profile.size(); ++i) {
      require(n.speed_profile[i].first > n.speed_profile[i - 1].first,
              who + ": speed_profile times must increase");
    }
  }
  if (!sim.neighbours.empty() && options.neighbour_sender == NeighbourSender::kRoadside) {
    require(known(limits.known_roadside_ids, options.roadside_id),
            "roadside id " + std::to_string(options.roadside_id) +
                " is not in telemetry.limits.known_roadside_ids");
  }
}

}  // namespace

std::int64_t SimBridge::Schedule::next() const noexcept {
  return kStartNs + static_cast<std::int64_t>(std::llround(static_cast<double>(k) * period_ns));
}

SimBridge::SimBridge(const runtime::DaemonConfig& config, lcm::LCM* lcm,
                     std::function<std::uint64_t()> delivered, SimBridgeOptions options)
    : config_(config),
      sim_(checked_sim(config)),
      options_(options),
      lcm_(lcm),
      delivered_(std::move(delivered)),
      clock_(*this),
      vehicle_(config.vehicle, sim_.plant, sim_.speed_time_constant_s, plant_effects(sim_.effects)),
      pca_(config.pwm.chip.oscillator_hz),
      position_rng_(sim_.seed),
      gyro_rng_(sim_.seed ^ 0xA5A5A5A5DEADBEEFULL),
      effects_(effect_processes(sim_, config.control.sample_time_s)) {
  check_setup(config, sim_, options_);
  const auto& d = config.devices;

  physics_step_ns_ = std::llround(sim_.physics_step_s * 1e9);
  duration_ns_ = sim_.duration_s * 1e9;
  start_centre_y_m_ = config.lane.lane0_centre_y_m + config.lane.start_lane * config.lane.width_m;
  hedgehog_address_ = options_.hedgehog_address != 0
                          ? options_.hedgehog_address
                          : (d.hedgehog_address != 0 ? d.hedgehog_address : 1);
  epoch0_us_ = options_.epoch_us != 0 ? options_.epoch_us : wall_ns(CLOCK_REALTIME) / 1000;
  neighbour_channel_ = config.telemetry.inputs[telemetry::index(telemetry::Input::kNeighbours)];

  vehicle_.reset(config.lane.road_start_x_m, start_centre_y_m_ + sim_.initial_x1_m,
                 sim_.initial_heading_rad, 0.0);
  pca_.set_logging(false);
  pca_.set_time_us(now_ns_ / 1000);

  hal::linux_::SerialPortConfig sp;
  sp.device_path = pty_.slave_path();
  sp.baud = d.serial_baud;
  serial_ = std::make_unique<hal::linux_::SerialPort>(sp);

  physics_ = {static_cast<double>(physics_step_ns_), 0, true};
  position_ = {1e9 / sim_.position_rate_hz, 0, true};
  imu_ = {sim_.imu_rate_hz > 0.0 ? 1e9 / sim_.imu_rate_hz : 0.0, 0, sim_.imu_rate_hz > 0.0};
  neighbour_schedule_ = {sim_.neighbour_rate_hz > 0.0 ? 1e9 / sim_.neighbour_rate_hz : 0.0, 0,
                         !sim_.neighbours.empty()};
  depth_schedule_ = {1e9 / sim_.depth_rate_hz, 0, !sim_.obstacles.empty()};
  depth_channel_ = config.telemetry.inputs[telemetry::index(telemetry::Input::kDepth)];
  latency_ns_ = std::llround(sim_.position_latency_s * 1e9);
  pending_.resize(
      static_cast<std::size_t>(std::ceil(sim_.position_latency_s * sim_.position_rate_hz)) + 4);
  out_.resize(kSerialBufferBytes);
  neighbour_states_.resize(sim_.neighbours.size());
  trigger_base_m_.assign(sim_.neighbours.size(), 0.0);
  neighbour_triggers_ns_.assign(sim_.neighbours.size(), -1);
  lcm_buffer_.resize(static_cast<std::size_t>(
      std::max(adpilot::neighbours_t().getEncodedSize(), adpilot::leader_t().getEncodedSize())));
  leader_channel_ = config.telemetry.inputs[telemetry::index(telemetry::Input::kLeader)];
  for (std::size_t i = 0; i < sim_.neighbours.size(); ++i) {
    if (sim_.neighbours[i].vehicle_id == sim_.platoon_leader_id) {
      leader_index_ = static_cast<int>(i);
    }
  }
  check_trigger(now_ns_);
  update_neighbours(now_ns_);
}

SimBridge::~SimBridge() = default;

std::function<std::uint64_t()> inbound_handled(const telemetry::Telemetry& telemetry) {
  return [&telemetry] {
    std::uint64_t n = 0;
    for (const telemetry::Input channel :
         {telemetry::Input::kNeighbours, telemetry::Input::kLeader, telemetry::Input::kDepth}) {
      const telemetry::InputStats s = telemetry.inbound().stats(channel);
      n += s.received + s.rejected_total();  // a refused message was handled too: never wait
                                             // for it
    }
    return n;
  };
}

std::int64_t SimBridge::epoch_us(std::int64_t monotonic_ns) const {
  return epoch0_us_ + (monotonic_ns - kStartNs) / 1000;
}

bool SimBridge::true_lateral_state(double centre_y_m, Eigen::Vector4d* x) const {
  if (x != nullptr) {
    *x = vehicle_.lateral_state(centre_y_m);
  }
  return true;
}

double SimBridge::ego_position_m() const noexcept {
  return vehicle_.state().x_m - config_.lane.road_start_x_m + 0.5 * config_.vehicle_length_m;
}

void SimBridge::read_actuators() noexcept {
  const auto& act = config_.pwm.actuation;
  const double steer_pulse = pca_.pulse_us(config_.devices.steering_channel);
  if (steer_pulse > 0.0) {  // no pulse (off / asleep): the servo holds where it is
    const double deg = actuation::steering_servo_deg_from_pulse(act.steering, steer_pulse);
    servo_deg_ = std::clamp(deg, 90.0 - kMechanicalStopDeg, 90.0 + kMechanicalStopDeg);
    steering_rad_ = (servo_deg_ - 90.0) * kPi / 180.0;  // servo 90 = straight, + = left
  }
  const double throttle_pulse = pca_.pulse_us(config_.devices.throttle_channel);
  if (!(throttle_pulse > 0.0)) {
    commanded_speed_mps_ = 0.0;  // no signal: the ESC's failsafe is neutral
    return;
  }
  const double v = actuation::speed_mps_from_throttle_pulse(act.esc, throttle_pulse);
  if (v == 0.0) {  // dead band = neutral: arms the ESC, ends a brake
    esc_armed_ = true;
    esc_forward_ = false;
    commanded_speed_mps_ = 0.0;
  } else if (!esc_armed_) {
    commanded_speed_mps_ = 0.0;  // a Traxxas ESC arms only on neutral
  } else if (v > 0.0) {
    esc_forward_ = true;
    commanded_speed_mps_ = v;
  } else {
    // Reverse after forward is a brake until the ESC has seen neutral (pca9685.md §5.2).
    commanded_speed_mps_ = (act.esc.brake_before_reverse && esc_forward_) ? 0.0 : v;
  }
}

void SimBridge::integrate(std::int64_t to_ns) {
  if (to_ns <= now_ns_) {
    return;
  }
  vehicle_.step(steering_rad_, commanded_speed_mps_, static_cast<double>(to_ns - now_ns_) * 1e-9,
                effects_.disturbances.current());
  ++counters_.physics_steps;
  now_ns_ = to_ns;
  pca_.set_time_us(now_ns_ / 1000);
  check_trigger(now_ns_);
}

void SimBridge::append(const std::uint8_t* data, std::size_t size) {
  if (out_size_ + size > out_.size()) {
    flush_serial();
  }
  std::copy(data, data + size, out_.begin() + static_cast<std::ptrdiff_t>(out_size_));
  out_size_ += size;
}

void SimBridge::flush_serial() {
  if (out_size_ == 0) {
    return;
  }
  const std::size_t written = pty_.write_all(out_.data(), out_size_);
  counters_.bytes_written += written;
  counters_.bytes_dropped += out_size_ - written;
  wait_target_ += written;
  wrote_ = true;
  out_size_ = 0;
}

void SimBridge::measure_position(std::int64_t t_ns) {
  const sim::VehicleState& v = vehicle_.state();
  PendingFix f;
  f.measured_ns = t_ns;
  f.emit_ns = t_ns + latency_ns_;
  f.x_m = v.x_m;
  f.y_m = v.y_m;
  if (sim_.position_noise_m > 0.0 && sim_.effects.position_noise_correlation_s > 0.0) {
    const double dt = 1.0 / sim_.position_rate_hz;  // AR(1) error on the fix grid
    f.x_m += effects_.position_error_x.step(dt, position_rng_);
    f.y_m += effects_.position_error_y.step(dt, position_rng_);
  } else if (sim_.position_noise_m > 0.0) {
    f.x_m += sim_.position_noise_m * position_rng_.normal();
    f.y_m += sim_.position_noise_m * position_rng_.normal();
  }
  if (effects_.dropout.drop(static_cast<double>(t_ns - kStartNs) * 1e-9)) {
    ++counters_.position_dropouts;  // measured (the noise streams advanced), never written
    return;
  }
  if (pending_count_ == pending_.size()) {  // cannot happen with the sized queue; keep newest
    pending_head_ = (pending_head_ + 1) % pending_.size();
    --pending_count_;
  }
  pending_[(pending_head_ + pending_count_) % pending_.size()] = f;
  ++pending_count_;
}

void SimBridge::emit_fixes(std::int64_t t_ns) {
  namespace mm = sim::marvelmind;
  while (pending_count_ > 0 && pending_[pending_head_].emit_ns <= t_ns) {
    const PendingFix& f = pending_[pending_head_];
    mm::PositionMm p;
    p.timestamp_ms = mm::seconds_to_ms_u32(static_cast<double>(f.measured_ns - kStartNs) * 1e-9);
    p.x_mm = mm::metres_to_mm(f.x_m);
    p.y_mm = mm::metres_to_mm(f.y_m);
    p.z_mm = mm::metres_to_mm(options_.hedgehog_height_m);
    p.address = hedgehog_address_;
    p.latency_ms = static_cast<std::uint16_t>(std::llround((t_ns - f.measured_ns) * 1e-6));
    std::uint8_t frame[mm::kPositionMmFrameSize];
    append(frame, mm::encode_position_mm(p, frame, sizeof frame));
    ++counters_.position_frames;
    pending_head_ = (pending_head_ + 1) % pending_.size();
    --pending_count_;
  }
}

void SimBridge::emit_imu(std::int64_t t_ns) {
  namespace mm = sim::marvelmind;
  const sim::VehicleState& v = vehicle_.state();
  const std::uint32_t stamp = mm::seconds_to_ms_u32(static_cast<double>(t_ns - kStartNs) * 1e-9);
  double yaw_rate = v.yaw_rate_radps;
  if (sim_.effects.gyro_bias_radps != 0.0 || sim_.effects.gyro_bias_walk_radps_per_sqrt_s > 0.0) {
    yaw_rate += effects_.gyro_bias.sample(1.0 / sim_.imu_rate_hz);
  }
  if (sim_.gyro_noise_radps > 0.0) {
    yaw_rate += sim_.gyro_noise_radps * gyro_rng_.normal();
  }
  // Body axes x forward, y left, z up; a level accelerometer reads +1 g on z.
  mm::ImuRaw raw;
  raw.accel_mg = {mm::mps2_to_mg(vehicle_.longitudinal_accel_mps2()),
                  mm::mps2_to_mg(vehicle_.lateral_accel_mps2()),
                  mm::mps2_to_mg(kStandardGravityMps2)};
  raw.gyro_lsb = {0, 0, mm::radps_to_gyro_lsb(yaw_rate)};
  raw.address = hedgehog_address_;
  raw.timestamp_ms = stamp;
  std::uint8_t frame[mm::kImuFusedFrameSize];
  append(frame, mm::encode_imu_raw(raw, frame, sizeof frame));
  ++counters_.imu_frames;
  if (options_.fused_imu) {
    mm::ImuFused f;
    f.position_mm = {mm::metres_to_mm(v.x_m), mm::metres_to_mm(v.y_m),
                     mm::metres_to_mm(options_.hedgehog_height_m)};
    // Yaw about +z (convention undocumented by Marvelmind, marvelmind.md §2.6).
    f.quaternion_wxyz = {mm::unit_to_q10000(std::cos(0.5 * v.heading_rad)), 0, 0,
                         mm::unit_to_q10000(std::sin(0.5 * v.heading_rad))};
    f.velocity_mm_s = {mm::metres_to_mm16(v.speed_mps * std::cos(v.heading_rad)),
                       mm::metres_to_mm16(v.y_rate_mps), 0};
    f.accel_mm_s2 = {mm::metres_to_mm16(vehicle_.longitudinal_accel_mps2()),
                     mm::metres_to_mm16(vehicle_.lateral_accel_mps2()), 0};
    f.address = hedgehog_address_;
    f.timestamp_ms = stamp;
    append(frame, mm::encode_imu_fused(f, frame, sizeof frame));
    ++counters_.fused_frames;
  }
}

void SimBridge::wait_delivery() {
  if (wrote_) {
    std::size_t target = wait_target_;
    if (target > kTtyQueueCapacity) {
      ++counters_.serial_backlog;  // the daemon is not draining the port: cannot all be queued
      target = kTtyQueueCapacity;
    }
    if (!pty_.wait_readable(target, options_.delivery_timeout_ms)) {
      ++counters_.serial_delivery_timeouts;
    }
  }
  if (lcm_ != nullptr && delivered_ && published_ > 0) {
    // The daemon's telemetry thread dispatches LCM messages: nothing to block on here, so check
    // the count and yield, bounded.
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(options_.delivery_timeout_ms);
    while (delivered_() < published_) {
      if (std::chrono::steady_clock::now() >= deadline) {
        ++counters_.neighbour_delivery_timeouts;
        break;
      }
      ::sched_yield();
    }
  }
}

void SimBridge::pace(std::int64_t deadline_ns) noexcept {
  if (!(options_.realtime_factor > 0.0)) {
    return;
  }
  const double sim_elapsed_ns = static_cast<double>(deadline_ns - kStartNs);
  if (wall_start_ns_ == 0) {
    wall_start_ns_ = wall_ns(CLOCK_MONOTONIC) -
                     static_cast<std::int64_t>(sim_elapsed_ns / options_.realtime_factor);
    return;
  }
  const std::int64_t target =
      wall_start_ns_ + static_cast<std::int64_t>(sim_elapsed_ns / options_.realtime_factor);
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(target / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(target % 1'000'000'000);
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

std::int64_t SimBridge::next_event_ns(std::int64_t deadline_ns) const noexcept {
  std::int64_t next = std::min(deadline_ns, physics_.next());
  next = std::min(next, position_.next());
  if (imu_.enabled) {
    next = std::min(next, imu_.next());
  }
  if (neighbour_schedule_.enabled) {
    next = std::min(next, neighbour_schedule_.next());
  }
  if (depth_schedule_.enabled) {
    next = std::min(next, depth_schedule_.next());
  }
  if (pending_count_ > 0) {
    next = std::min(next, pending_[pending_head_].emit_ns);
  }
  return next;
}

hal::ReadResult SimBridge::WaitingSerial::read(std::uint8_t* data, std::size_t capacity,
                                               int timeout_ms) noexcept {
  if (timeout_ms > 0) {
    const std::int64_t deadline = bridge_.now_ns_ + std::int64_t{timeout_ms} * 1'000'000;
    while (bridge_.now_ns_ < deadline && bridge_.pty_.readable() == 0) {
      bridge_.advance_to(std::max(bridge_.next_event_ns(deadline), bridge_.now_ns_ + 1));
    }
  }
  return bridge_.serial_->read(data, capacity, 0);
}

void SimBridge::advance_to(std::int64_t deadline_ns) {
  if (deadline_ns <= now_ns_) {
    return;
  }
  ++counters_.advances;
  read_actuators();  // the daemon writes only between sleeps: the inputs hold over the interval
  wrote_ = false;
  wait_target_ = pty_.readable();  // what the daemon left unread, plus what is written now
  while (now_ns_ < deadline_ns) {
    const std::int64_t next = next_event_ns(deadline_ns);
    integrate(next);
    if (physics_.next() <= now_ns_) {
      ++physics_.k;
      if (effects_.disturbances.enabled()) {  // a new physics step starts: its disturbance
        effects_.disturbances.advance(sim_.physics_step_s);
      }
    }
    if (position_.next() <= now_ns_) {
      measure_position(now_ns_);
      ++position_.k;
    }
    emit_fixes(now_ns_);
    if (imu_.enabled && imu_.next() <= now_ns_) {
      emit_imu(now_ns_);
      ++imu_.k;
    }
    if (neighbour_schedule_.enabled && neighbour_schedule_.next() <= now_ns_) {
      publish_neighbours(now_ns_);
      ++neighbour_schedule_.k;
    }
    if (depth_schedule_.enabled && depth_schedule_.next() <= now_ns_) {
      publish_depth(now_ns_);
      ++depth_schedule_.k;
    }
  }
  update_neighbours(now_ns_);
  flush_serial();
  wait_delivery();
  pace(deadline_ns);
  // The tick that starts now is the run's last once sim.duration_s have passed.
  if (static_cast<double>(now_ns_ - kStartNs) >= duration_ns_) {
    finished_.store(true, std::memory_order_relaxed);
  }
}

}  // namespace adpilot::sim
