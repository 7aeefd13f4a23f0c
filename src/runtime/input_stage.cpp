// The daemon's input stage (input_stage.hpp): serial bytes into the Marvelmind parser, inbound
// LCM (commands first, then neighbours, depth and the leader), the joystick.
#include "adpilot/runtime/input_stage.hpp"

#include <algorithm>

#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::runtime {

namespace {

drivers::marvelmind::ParserConfig parser_config(const DaemonConfig& config) {
  drivers::marvelmind::ParserConfig p;
  if (config.devices.hedgehog_address != 0) {
    p.hedgehog_address = config.devices.hedgehog_address;
  }
  return p;
}

// What the controller reads of the joystick's state.
control::JoystickInput joystick_input(const hal::JoystickState& js) noexcept {
  control::JoystickInput j;
  j.connected = js.connected;
  j.manual_active = js.manual_active;
  j.steering = js.steering;
  j.throttle = js.throttle;
  j.estop_held = js.estop_held;
  j.engage_presses = js.engage_presses;
  j.estop_presses = js.estop_presses;
  j.change_left_presses = js.change_left_presses;
  j.change_right_presses = js.change_right_presses;
  return j;
}

}  // namespace

// Marvelmind samples → Inputs::samples, their device times mapped onto the host's clock.
class InputStage::Collector final : public drivers::marvelmind::Sink {
 public:
  Collector(InputStage& stage, Inputs& in) : stage_(stage), in_(in) {}
  void on_position(const drivers::marvelmind::PositionSample& s) override {
    InputSample& out = next(InputSample::Kind::kFix);
    const std::int64_t latency_us = static_cast<std::int64_t>(s.latency_ms) * 1000;
    out.fix.utime_us = stage_.position_time_.map(s.device_time_us, s.receive_utime_us - latency_us);
    out.fix_latency_us = latency_us;
    out.fix.x_m = s.x_m;
    out.fix.y_m = s.y_m;
    out.fix.valid = drivers::marvelmind::is_fix(s);
    ++stage_.counters_.fixes;
  }
  void on_imu_raw(const drivers::marvelmind::ImuRawSample& s) override {
    InputSample& out = next(InputSample::Kind::kImu);
    out.imu.utime_us = stage_.imu_time_.map(s.device_time_us, s.receive_utime_us);
    out.imu.yaw_rate_radps = s.gyro_radps[2];
    out.imu.yaw_rate_valid = s.gyro_valid;
    out.imu.accel_forward_mps2 = s.accel_mps2[0];
    out.imu.accel_valid = false;  // the hedgehog's mounting on the car decides; off by default
    ++stage_.counters_.imu_samples;
  }

 private:
  // kMaxSamplesPerTick bounds what one read can decode (input_stage.hpp); the last slot is
  // reused rather than written past, should that bound ever be broken.
  InputSample& next(InputSample::Kind kind) noexcept {
    const std::size_t i = std::min(in_.sample_count, in_.samples.size() - 1);
    in_.sample_count = i + 1;
    InputSample& s = in_.samples[i];
    s = InputSample{};
    s.kind = kind;
    return s;
  }
  InputStage& stage_;
  Inputs& in_;
};

InputStage::InputStage(const DaemonConfig& config, Bridge& bridge, telemetry::Telemetry* telemetry)
    : bridge_(bridge),
      telemetry_(telemetry),
      leader_id_(config.platoon.leader_id),
      parser_(parser_config(config)),
      neighbour_tracks_(config.safety.manoeuvre.gap) {}

ReadStatus InputStage::read(std::int64_t now_ns, Inputs& in) noexcept {
  control::ControllerInput& c = in.controller;
  c = control::ControllerInput{};
  c.now_us = now_ns / 1000;
  c.now_epoch_us = bridge_.epoch_us(now_ns);
  in.wall_us = bridge_.wall_us(now_ns);
  if (!awaited_) {
    in.sample_count = 0;
    in.early_count = 0;
  }
  if (!(awaited_ && awaited_fix_)) {
    read_serial(c.now_us, in);
  }
  awaited_ = false;
  awaited_fix_ = false;
  drain_inbound(in);
  if (const hal::JoystickState* js = bridge_.poll_joystick()) {
    in.joystick = joystick_input(*js);
    c.op.joystick = &in.joystick;
  }
  neighbour_tracks_.table(c.now_epoch_us, neighbours_);
  c.neighbours = &neighbours_;
  c.last_command_epoch_us = last_command_us_;
  c.depth.valid = depth_valid_;
  c.depth.utime_us = depth_.utime;
  c.depth.centre_m = depth_.centre_m;
  c.depth.left_m = depth_.left_m;
  c.depth.right_m = depth_.right_m;
  c.leader_valid = leader_valid_;
  c.leader_utime_us = leader_.utime;
  c.leader_lane = leader_.lane;
  c.leader.x_m = leader_.x_m;
  c.leader.y_m = leader_.y_m;
  c.leader.yaw_rad = leader_.yaw_rad;
  c.leader.speed_mps = leader_.speed_mps;
  c.leader.yaw_rate_radps = leader_.yaw_rate_radps;
  c.leader.accel_mps2 = leader_.accel_mps2;
  c.leader.curvature_1pm = leader_.curvature_1pm;
  ReadStatus status;
  status.serial_down = serial_down_;
  return status;
}

// One read's bytes into the parser, or the link's state; false when the link is down.
bool InputStage::feed_chunk(const hal::ReadResult& r, std::int64_t now_us, Inputs& in) noexcept {
  if (r.status == hal::ReadStatus::kData) {
    serial_down_ = false;
    counters_.serial_bytes += r.bytes;
    Collector collector(*this, in);
    parser_.feed(serial_buffer_.data(), r.bytes, now_us, collector);
    return true;
  }
  if (r.status == hal::ReadStatus::kDisconnected || r.status == hal::ReadStatus::kError ||
      r.status == hal::ReadStatus::kEndOfStream) {
    if (!serial_down_) {
      ++counters_.serial_errors;
      parser_.discard_partial();
    }
    serial_down_ = true;
    return false;
  }
  return true;
}

void InputStage::read_serial(std::int64_t now_us, Inputs& in) noexcept {
  hal::ByteStream& serial = bridge_.serial();
  for (int i = 0; i < kMaxSerialReadsPerTick; ++i) {
    const hal::ReadResult r = serial.read(serial_buffer_.data(), serial_buffer_.size(), 0);
    if (!feed_chunk(r, now_us, in) || r.status != hal::ReadStatus::kData ||
        r.bytes < serial_buffer_.size()) {
      break;
    }
  }
}

AwaitResult InputStage::await_fix(std::int64_t after_us, std::int64_t deadline_ns, Inputs& in,
                                  EarlySink* early) noexcept {
  if (!awaited_) {
    in.sample_count = 0;
    in.early_count = 0;
  }
  awaited_ = true;
  awaited_fix_ = false;
  MonotonicClock& clock = bridge_.clock();
  AwaitResult result;
  for (int i = 0; i < kMaxAwaitReads; ++i) {
    const std::int64_t left_ns = deadline_ns - clock.now_ns();
    if (left_ns <= 0) {
      break;
    }
    const int timeout_ms = static_cast<int>((left_ns + 999'999) / 1'000'000);
    const hal::ReadResult r =
        bridge_.serial().read(serial_buffer_.data(), serial_buffer_.size(), timeout_ms);
    const std::int64_t came_ns = clock.now_ns();
    const std::size_t first = in.sample_count;
    if (!feed_chunk(r, came_ns / 1000, in) || r.status != hal::ReadStatus::kData) {
      break;
    }
    for (std::size_t j = first; j < in.sample_count; ++j) {
      const InputSample& s = in.samples[j];
      if (s.kind == InputSample::Kind::kFix && s.fix.utime_us > after_us) {
        awaited_fix_ = true;
        result.fix = true;
        result.work_start_ns = came_ns;
        return result;
      }
    }
    if (early != nullptr) {
      for (; in.early_count < in.sample_count; ++in.early_count) {
        early->feed(in.samples[in.early_count]);
      }
    }
  }
  result.work_start_ns = clock.now_ns();
  return result;
}

void InputStage::merge_neighbours(const adpilot::neighbours_t& m) noexcept {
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

void InputStage::drain_inbound(Inputs& in) noexcept {
  if (telemetry_ == nullptr) {
    return;
  }
  telemetry::Inbound& inbound = telemetry_->inbound();
  const std::int64_t now_epoch_us = in.controller.now_epoch_us;
  const std::int64_t now_wall_us = in.wall_us;
  control::OperatorInput& op = in.controller.op;
  // Commands first, from their own queue. Freshness is judged on the wall clock now; utimes come
  // back on the loop's epoch timeline.
  const std::size_t c =
      inbound.drain(now_epoch_us, now_wall_us, command_batch_.data(), command_batch_.size());
  using C = adpilot::operator_command_t;
  for (std::size_t i = 0; i < c; ++i) {
    ++counters_.commands;
    last_command_us_ = std::max(last_command_us_, command_batch_[i].utime);
    switch (command_batch_[i].command) {
      case C::COMMAND_ENGAGE:
        op.engage = true;
        break;
      case C::COMMAND_DISENGAGE:
      case C::COMMAND_STOP:
        op.disengage = true;
        break;
      case C::COMMAND_LANE_CHANGE_LEFT:
        op.request = safety::Request::kChangeLeft;
        break;
      case C::COMMAND_LANE_CHANGE_RIGHT:
        op.request = safety::Request::kChangeRight;
        break;
      case C::COMMAND_HEARTBEAT:  // only the link's age (last_command_us_ above)
      default:
        break;
    }
  }
  const std::size_t n =
      inbound.drain(now_epoch_us, now_wall_us, neighbour_batch_.data(), neighbour_batch_.size());
  for (std::size_t i = 0; i < n; ++i) {
    merge_neighbours(neighbour_batch_[i]);
  }
  const std::size_t nd =
      inbound.drain(now_epoch_us, now_wall_us, depth_batch_.data(), depth_batch_.size());
  for (std::size_t i = 0; i < nd; ++i) {  // keep the newest reading
    const adpilot::depth_t& m = depth_batch_[i];
    if (!depth_valid_ || m.utime >= depth_.utime) {
      depth_ = m;
      depth_valid_ = true;
    }
    ++counters_.depth_messages;
  }
  const std::size_t nl =
      inbound.drain(now_epoch_us, now_wall_us, leader_batch_.data(), leader_batch_.size());
  for (std::size_t i = 0; i < nl; ++i) {  // the newest message of the leader we follow
    const adpilot::leader_t& m = leader_batch_[i];
    if (m.vehicle_id == leader_id_ && (!leader_valid_ || m.utime >= leader_.utime)) {
      leader_ = m;
      leader_valid_ = true;
    }
    ++counters_.leader_messages;
  }
}

}  // namespace adpilot::runtime
