// The daemon's per-tick I/O (daemon.hpp): serial bytes into the Marvelmind parser, inbound LCM
// (commands first, then neighbours, depth and the leader), and the PCA9685 writes.
#include <algorithm>

#include "adpilot/runtime/daemon.hpp"
#include "adpilot/telemetry/telemetry.hpp"
#include "daemon_sink.hpp"

namespace adpilot::runtime {

namespace {

constexpr int kMaxSerialReadsPerTick = 16;

}  // namespace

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
                           control::OperatorInput* op) noexcept {
  if (telemetry_ == nullptr) {
    return;
  }
  telemetry::Inbound& in = telemetry_->inbound();
  // Commands first, from their own queue. Freshness is judged on the wall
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
      case C::COMMAND_HEARTBEAT:  // only the link's age (last_command_us_ above)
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

}  // namespace adpilot::runtime
