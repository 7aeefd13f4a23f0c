// The simulator's bridge, part 2: the scripted world around the car — neighbours driving their
// speed profiles (started by the car's lateral offset when so configured), the obstacle the depth
// camera sees, the leader the follower reads, and their LCM messages. Part 1 (clock, plant,
// Marvelmind frames, delivery waits, pacing) is bridge.cpp.
#include <lcm/lcm.h>

#include <algorithm>
#include <cmath>
#include <lcm/lcm-cpp.hpp>

#include "adpilot/sim/bridge.hpp"
#include "adpilot/telemetry/messages.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::sim {
namespace {

// ∫₀^τ v(u) du for a piecewise-linear profile: the first knot's speed before its time, linear
// between knots, the last knot's speed after it. Exact (trapezoids).
double profile_distance_m(const std::vector<std::pair<double, double>>& knots, double tau_s) {
  if (knots.empty() || tau_s <= 0.0) {
    return 0.0;
  }
  double d = 0.0;
  double t = 0.0;
  double v = knots.front().second;
  for (const auto& [tk, vk] : knots) {
    if (tk <= t) {
      v = vk;
      continue;
    }
    const double t_end = std::min(tk, tau_s);
    // speed at t_end on the segment (t, v) → (tk, vk)
    const double v_end = v + (vk - v) * (t_end - t) / (tk - t);
    d += 0.5 * (v + v_end) * (t_end - t);
    if (tau_s <= tk) {
      return d;
    }
    t = tk;
    v = vk;
  }
  return d + v * (tau_s - t);
}

double profile_speed_mps(const std::vector<std::pair<double, double>>& knots, double tau_s) {
  if (knots.empty()) {
    return 0.0;
  }
  if (tau_s <= knots.front().first) {
    return knots.front().second;
  }
  for (std::size_t i = 1; i < knots.size(); ++i) {
    if (tau_s <= knots[i].first) {
      const auto& a = knots[i - 1];
      const auto& b = knots[i];
      return a.second + (b.second - a.second) * (tau_s - a.first) / (b.first - a.first);
    }
  }
  return knots.back().second;
}

}  // namespace

void SimBridge::check_trigger(std::int64_t t_ns) noexcept {
  const double offset = std::abs(vehicle_.state().y_m - start_centre_y_m_);
  for (std::size_t i = 0; i < sim_.neighbours.size(); ++i) {
    const runtime::ScriptedNeighbour& n = sim_.neighbours[i];
    if (n.trigger_lateral_offset_m > 0.0 && neighbour_triggers_ns_[i] < 0 &&
        offset >= n.trigger_lateral_offset_m) {
      neighbour_triggers_ns_[i] = t_ns;
      const double v0 = n.speed_profile.empty() ? 0.0 : n.speed_profile.front().second;
      trigger_base_m_[i] = n.start_position_m + v0 * static_cast<double>(t_ns - kStartNs) * 1e-9;
      if (counters_.trigger_time_ns < 0) {
        counters_.trigger_time_ns = t_ns - kStartNs;
      }
    }
  }
}

void SimBridge::update_neighbours(std::int64_t t_ns) noexcept {
  const double t = static_cast<double>(t_ns - kStartNs) * 1e-9;
  for (std::size_t i = 0; i < sim_.neighbours.size(); ++i) {
    const runtime::ScriptedNeighbour& n = sim_.neighbours[i];
    NeighbourState& s = neighbour_states_[i];
    s.vehicle_id = n.vehicle_id;
    s.lane = n.lane;
    const double v0 = n.speed_profile.empty() ? 0.0 : n.speed_profile.front().second;
    if (n.trigger_lateral_offset_m > 0.0) {
      if (neighbour_triggers_ns_[i] < 0) {  // profile not started: the first knot's speed holds
        s.position_m = n.start_position_m + v0 * t;
        s.speed_mps = v0;
      } else {
        const double tau = static_cast<double>(t_ns - neighbour_triggers_ns_[i]) * 1e-9;
        s.position_m = trigger_base_m_[i] + profile_distance_m(n.speed_profile, tau);
        s.speed_mps = profile_speed_mps(n.speed_profile, tau);
      }
    } else {
      s.position_m = n.start_position_m + profile_distance_m(n.speed_profile, t);
      s.speed_mps = profile_speed_mps(n.speed_profile, t);
    }
  }
}

double SimBridge::depth_to_obstacle_m(int lane) const noexcept {
  if (lane < 0 || lane >= config_.lane.count) {
    return 0.0;  // the road's edge: nothing to drive into
  }
  const double ego = ego_position_m();
  double nearest = sim_.depth_max_range_m;
  for (const runtime::SimObstacle& o : sim_.obstacles) {
    if (o.lane == lane && o.position_m >= ego) {
      nearest = std::min(nearest, o.position_m - ego);
    }
  }
  return nearest;
}

int SimBridge::ego_lane() const noexcept {
  const double side =
      config_.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  const double f =
      side * (vehicle_.state().y_m - config_.lane.lane0_centre_y_m) / config_.lane.width_m;
  return static_cast<int>(std::lround(f));
}

void SimBridge::publish_depth(std::int64_t t_ns) {
  // A forward camera split into three regions: the car's own lane (by where its centre is),
  // and the lanes to its left and right; "nothing seen" is the sensor's range.
  const int lane = ego_lane();
  depth_.centre_m = depth_to_obstacle_m(lane);
  depth_.left_m = depth_to_obstacle_m(lane + 1);
  depth_.right_m = depth_to_obstacle_m(lane - 1);
  if (lcm_ == nullptr) {
    return;
  }
  adpilot::depth_t m{};
  m.utime = epoch_us(t_ns);
  m.frame = static_cast<std::int64_t>(depth_schedule_.k);
  m.centre_m = static_cast<float>(depth_.centre_m);
  m.left_m = static_cast<float>(depth_.left_m);
  m.right_m = static_cast<float>(depth_.right_m);
  m.max_range_m = static_cast<float>(sim_.depth_max_range_m);
  const int size = m.encode(lcm_buffer_.data(), 0, static_cast<int>(lcm_buffer_.size()));
  if (size > 0 && lcm_publish(lcm_->getUnderlyingLCM(), depth_channel_.c_str(), lcm_buffer_.data(),
                              static_cast<unsigned>(size)) == 0) {
    ++counters_.depth_messages;
    ++published_;
  }
}

void SimBridge::publish_leader(std::int64_t t_ns) {
  // The platoon leader's own V2V broadcast: its map pose (reference point at the body centre, as
  // the ego car's hedgehog), speed and acceleration, on a straight lane.
  const NeighbourState& s = neighbour_states_[static_cast<std::size_t>(leader_index_)];
  const double side =
      config_.lane.convention == estimation::LateralConvention::kModelYLeft ? 1.0 : -1.0;
  adpilot::leader_t m{};
  m.utime = epoch_us(t_ns);
  m.vehicle_id = s.vehicle_id;
  m.lane = static_cast<std::int8_t>(s.lane);
  m.x_m = config_.lane.road_start_x_m + s.position_m - 0.5 * config_.vehicle_length_m;
  m.y_m = config_.lane.lane0_centre_y_m + side * s.lane * config_.lane.width_m;
  m.yaw_rad = 0.0;
  m.position_m = s.position_m - config_.vehicle_length_m;  // rear bumper
  m.speed_mps = s.speed_mps;
  m.accel_mps2 = leader_last_ns_ >= 0 && t_ns > leader_last_ns_
                     ? (s.speed_mps - leader_last_speed_mps_) / ((t_ns - leader_last_ns_) * 1e-9)
                     : 0.0;
  m.yaw_rate_radps = 0.0;
  m.curvature_1pm = 0.0;
  leader_last_speed_mps_ = s.speed_mps;
  leader_last_ns_ = t_ns;
  const int size = m.encode(lcm_buffer_.data(), 0, static_cast<int>(lcm_buffer_.size()));
  if (size > 0 && lcm_publish(lcm_->getUnderlyingLCM(), leader_channel_.c_str(), lcm_buffer_.data(),
                              static_cast<unsigned>(size)) == 0) {
    ++counters_.leader_messages;
    ++published_;
  }
}

void SimBridge::publish_neighbours(std::int64_t t_ns) {
  update_neighbours(t_ns);
  if (lcm_ == nullptr) {
    return;
  }
  if (leader_index_ >= 0) {
    publish_leader(t_ns);
  }
  const std::int64_t utime = epoch_us(t_ns);
  auto send = [&](const adpilot::neighbours_t& m) {
    const int size = m.encode(lcm_buffer_.data(), 0, static_cast<int>(lcm_buffer_.size()));
    if (size > 0 && lcm_publish(lcm_->getUnderlyingLCM(), neighbour_channel_.c_str(),
                                lcm_buffer_.data(), static_cast<unsigned>(size)) == 0) {
      ++published_;
      ++counters_.neighbour_messages;
    }
  };
  auto fill = [&](adpilot::neighbour_t& e, const NeighbourState& s) {
    e = adpilot::neighbour_t{};
    e.utime = utime;
    e.vehicle_id = s.vehicle_id;
    e.lane = static_cast<std::int8_t>(s.lane);
    e.position_m = s.position_m;
    e.speed_mps = s.speed_mps;
  };
  adpilot::neighbours_t m{};
  m.utime = utime;
  if (options_.neighbour_sender == NeighbourSender::kRoadside) {
    m.sender_id = options_.roadside_id;
    m.source = adpilot::neighbours_t::SOURCE_ROADSIDE;
    m.count = static_cast<std::int8_t>(neighbour_states_.size());
    for (std::size_t i = 0; i < neighbour_states_.size(); ++i) {
      fill(m.vehicles[i], neighbour_states_[i]);
    }
    send(m);
  } else {
    for (const NeighbourState& s : neighbour_states_) {
      m.sender_id = s.vehicle_id;
      m.source = adpilot::neighbours_t::SOURCE_V2V;
      m.count = 1;
      fill(m.vehicles[0], s);
      send(m);
    }
  }
}

}  // namespace adpilot::sim
