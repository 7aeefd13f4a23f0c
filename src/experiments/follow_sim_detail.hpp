// Helpers shared by the follower simulation's parts (follow_simulation.cpp: plant, leader,
// Algorithm 6's data collection; follow_runs.cpp: the platoon and friction runs). Private to
// src/experiments.
#pragma once

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "adpilot/experiments/follow_simulation.hpp"

namespace adpilot::experiments::detail {

inline bool finite(const follow::VehicleState& s) {
  return std::isfinite(s.x_m) && std::isfinite(s.y_m) && std::isfinite(s.yaw_rad) &&
         std::isfinite(s.speed_mps) && std::isfinite(s.yaw_rate_radps) && std::isfinite(s.slip_rad);
}

// The follower one lane to the left of its equilibrium point behind `leader` (e = 0).
inline follow::VehicleState place_behind(const follow::LeaderState& leader,
                                         const follow::FollowerController& c,
                                         double lane_offset_m) {
  double steer = 0.0, slip = 0.0;
  if (!c.feedforward_model().feedforward(leader.speed_mps, leader.yaw_rate_radps, &steer, &slip)) {
    slip = 0.0;
  }
  follow::VehicleState f =
      follower_from_errors(leader, follow::ErrorState::Zero(), slip, c.spacing());
  const double course = f.yaw_rad + f.slip_rad;
  f.x_m -= lane_offset_m * std::sin(course);
  f.y_m += lane_offset_m * std::cos(course);
  return f;
}

class MetricsAccumulator {
 public:
  MetricsAccumulator(const follow::Matrix6d& q, const Eigen::Matrix2d& r) : q_(q), r_(r) {}
  void add(double dt, const follow::ErrorState& e, const follow::FollowInput& u_e) {
    const double z2 = e(0) * e(0) + e(1) * e(1);
    m_.cost += dt * (e.dot(q_ * e) + u_e.dot(r_ * u_e));
    m_.z_norm_report += dt * std::sqrt(z2);
    l2_ += dt * z2;
    m_.z_norm_l2 = std::sqrt(l2_);
    m_.input_energy += dt * u_e.squaredNorm();
    m_.max_abs_z = std::max(m_.max_abs_z, std::sqrt(z2));
    m_.max_abs_error = m_.max_abs_error.cwiseMax(e.cwiseAbs());
    m_.final_error = e;
  }
  const FollowerMetrics& metrics() const { return m_; }

 private:
  follow::Matrix6d q_;
  Eigen::Matrix2d r_;
  FollowerMetrics m_;
  double l2_ = 0.0;
};

inline void push_row(Trace* trace, std::vector<double> row) {
  if (trace) {
    trace->rows.push_back(std::move(row));
  }
}

}  // namespace adpilot::experiments::detail
