// Follower controller: learned feedforward (61) plus the initial or the learned feedback (75).
#include "adpilot/follow/controller.hpp"

#include <cmath>
#include <stdexcept>

namespace adpilot::follow {

namespace {

bool finite(const VehicleState& s) {
  return std::isfinite(s.x_m) && std::isfinite(s.y_m) && std::isfinite(s.yaw_rad) &&
         std::isfinite(s.speed_mps) && std::isfinite(s.yaw_rate_radps) && std::isfinite(s.slip_rad);
}

void check_spacing(const SpacingPolicy& s) {
  if (!std::isfinite(s.standstill_m) || !(s.standstill_m > 0.0) || !std::isfinite(s.headway_s) ||
      !(s.headway_s > 0.0)) {
    throw std::invalid_argument(
        "spacing policy needs d_s > 0 and t_s > 0 (the look-ahead point and the initial "
        "controller divide by them)");
  }
}

}  // namespace

FollowInput feedback_linearisation_input(const FeedbackLinearisation& fl,
                                         const SpacingPolicy& spacing, const LeaderState& leader,
                                         const VehicleState& follower, const LookAhead& g) {
  const double course_l = leader.yaw_rad + leader.slip_rad;
  const double course_f = follower.yaw_rad + follower.slip_rad;
  const Eigen::Vector2d t_l(std::cos(course_l), std::sin(course_l));
  const Eigen::Vector2d t_f(std::cos(course_f), std::sin(course_f));
  const Eigen::Vector2d n_f(-t_f(1), t_f(0));
  const Eigen::Vector2d s_dot =
      (leader.speed_mps + g.virtual_offset_m * leader.yaw_rate_radps) * t_l;
  const Eigen::Vector2d wanted = s_dot + fl.gain_per_s * (g.virtual_point - g.look_ahead_point);
  const double v = guarded_speed(follower.speed_mps);
  const double u1 = (wanted.dot(t_f) - follower.speed_mps) / spacing.headway_s;
  const double course_rate = wanted.dot(n_f) / g.spacing_m;
  const Eigen::Vector2d f = fl.model.f(v, follower.yaw_rate_radps);
  const Eigen::Matrix2d gm = fl.model.g(v);
  double delta = 0.0;
  if (std::abs(gm(1, 0)) > 1e-12) {
    delta =
        (course_rate - follower.yaw_rate_radps - f(1) - gm(1, 1) * follower.slip_rad) / gm(1, 0);
  }
  return FollowInput(u1, delta);
}

FollowerController::FollowerController(const LateralModelEstimate& feedforward,
                                       const SpacingPolicy& spacing,
                                       const FeedbackLinearisation& initial)
    : feedforward_(feedforward), spacing_(spacing), initial_(initial) {
  check_spacing(spacing);
  if (!std::isfinite(initial.gain_per_s) || !(initial.gain_per_s > 0.0)) {
    throw std::invalid_argument("feedback-linearisation gain must be finite and > 0");
  }
}

FollowerController::FollowerController(const LateralModelEstimate& feedforward,
                                       const SpacingPolicy& spacing, const PolicyWeights& learned)
    : feedforward_(feedforward), spacing_(spacing), mu_(learned), learned_(true) {
  check_spacing(spacing);
  if (!learned.allFinite()) {
    throw std::invalid_argument("learned policy weights must be finite");
  }
}

FollowInput FollowerController::feedback(const LeaderState& leader, const VehicleState& follower,
                                         const ErrorState& e, const LookAhead& geometry,
                                         const FollowInput& u_d) const {
  if (learned_) {
    return mu_.transpose() * phi_alpha(e, leader.speed_mps);  // (75)
  }
  return feedback_linearisation_input(initial_, spacing_, leader, follower, geometry) - u_d;
}

ControlOutput FollowerController::compute(const LeaderState& leader,
                                          const VehicleState& follower) const {
  ControlOutput out;
  if (!finite(leader) || !std::isfinite(leader.curvature_1pm) || !finite(follower)) {
    return out;
  }
  double steer_d = 0.0, slip_d = 0.0;
  if (!feedforward_.feedforward(leader.speed_mps, leader.yaw_rate_radps, &steer_d, &slip_d)) {
    return out;
  }
  out.u_d = FollowInput(accel_feedforward_ ? leader.accel_mps2 : 0.0, steer_d);  // (61)
  out.desired_slip_rad = slip_d;
  out.e = tracking_errors(leader, follower, slip_d, spacing_, &out.geometry);
  out.u_e = feedback(leader, follower, out.e, out.geometry, out.u_d);
  out.u = out.u_d + out.u_e;
  out.ok = out.u.allFinite() && out.e.allFinite();
  if (!out.ok) {
    out.u.setZero();
  }
  return out;
}

}  // namespace adpilot::follow
