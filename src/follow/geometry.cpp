// Car-following geometry, eqs. (39)–(43).
#include "adpilot/follow/geometry.hpp"

#include <cmath>

namespace adpilot::follow {

double guarded_speed(double speed_mps, double min_speed_mps) {
  if (!std::isfinite(speed_mps)) {
    return min_speed_mps;
  }
  if (std::abs(speed_mps) < min_speed_mps) {
    return speed_mps < 0.0 ? -min_speed_mps : min_speed_mps;
  }
  return speed_mps;
}

LookAhead look_ahead(const LeaderState& leader, const VehicleState& follower,
                     const SpacingPolicy& spacing) {
  LookAhead g;
  const double d = spacing.distance_m(follower.speed_mps);
  const double k = leader.curvature_1pm;
  g.spacing_m = d;
  g.virtual_offset_m = k * d * d / (1.0 + std::sqrt(1.0 + k * k * d * d));
  g.angle_rad = std::atan(k * d);  // (40)
  const double course_l = leader.yaw_rad + leader.slip_rad;
  const double course_f = follower.yaw_rad + follower.slip_rad;
  g.virtual_point = Eigen::Vector2d(leader.x_m + g.virtual_offset_m * std::sin(course_l),
                                    leader.y_m - g.virtual_offset_m * std::cos(course_l));
  g.look_ahead_point =
      Eigen::Vector2d(follower.x_m + d * std::cos(course_f), follower.y_m + d * std::sin(course_f));
  return g;
}

ErrorState tracking_errors(const LeaderState& leader, const VehicleState& follower,
                           double desired_slip_rad, const SpacingPolicy& spacing,
                           LookAhead* geometry) {
  const LookAhead g = look_ahead(leader, follower, spacing);
  const Eigen::Vector2d e12 = g.virtual_point - g.look_ahead_point;  // (42) e1, e2
  const double course_f = follower.yaw_rad + follower.slip_rad;
  const double psi = course_f + g.angle_rad;  // (43): frame rotated by φ_F + β_F + γ
  const double c = std::cos(psi), s = std::sin(psi);
  ErrorState e;
  e(0) = c * e12(0) + s * e12(1);
  e(1) = -s * e12(0) + c * e12(1);
  e(2) = (leader.yaw_rad + leader.slip_rad - g.angle_rad) - course_f;
  e(3) = leader.speed_mps - follower.speed_mps;
  e(4) = leader.yaw_rate_radps - follower.yaw_rate_radps;
  e(5) = desired_slip_rad - follower.slip_rad;
  if (geometry) {
    *geometry = g;
  }
  return e;
}

VehicleState follower_from_errors(const LeaderState& leader, const ErrorState& e,
                                  double desired_slip_rad, const SpacingPolicy& spacing) {
  VehicleState f;
  f.speed_mps = leader.speed_mps - e(3);
  f.yaw_rate_radps = leader.yaw_rate_radps - e(4);
  f.slip_rad = desired_slip_rad - e(5);
  const double d = spacing.distance_m(f.speed_mps);
  const double k = leader.curvature_1pm;
  const double gamma = std::atan(k * d);
  const double s = k * d * d / (1.0 + std::sqrt(1.0 + k * k * d * d));
  const double course_l = leader.yaw_rad + leader.slip_rad;
  const double course_f = course_l - gamma - e(2);
  const double psi = course_f + gamma;
  const double c = std::cos(psi), sn = std::sin(psi);
  const Eigen::Vector2d e12(c * e(0) - sn * e(1), sn * e(0) + c * e(1));  // R(ψ)·z
  const Eigen::Vector2d virtual_point(leader.x_m + s * std::sin(course_l),
                                      leader.y_m - s * std::cos(course_l));
  const Eigen::Vector2d h = virtual_point - e12;
  f.x_m = h(0) - d * std::cos(course_f);
  f.y_m = h(1) - d * std::sin(course_f);
  f.yaw_rad = course_f - f.slip_rad;
  return f;
}

}  // namespace adpilot::follow
