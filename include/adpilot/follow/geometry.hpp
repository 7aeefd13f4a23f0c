// Car-following geometry of the report's §2.2: spacing policy (39), the look-ahead angle (40),
// the virtual point S and the look-ahead point H (41), the tracking errors (42) and their
// rotation into the leader's course frame (43). Pure, allocation-free, RT-safe.
#pragma once

#include <Eigen/Core>

namespace adpilot::follow {

// e = [z1, z2, e3, e4, e5, e6]: position errors of H against S in the frame rotated by
// φ_F + β_F + γ (m), travel-angle error (rad), speed error (m/s), yaw-rate error (rad/s), slip
// error (rad).
using ErrorState = Eigen::Matrix<double, 6, 1>;
// u = [u1, u2] = [a_F (m/s²), δ (rad)], eq. (35).
using FollowInput = Eigen::Vector2d;

// p = [x, y, φ] and q = [v, ω, β] of eqs. (31)/(33).
struct VehicleState {
  double x_m = 0.0;
  double y_m = 0.0;
  double yaw_rad = 0.0;
  double speed_mps = 0.0;
  double yaw_rate_radps = 0.0;
  double slip_rad = 0.0;
};

// The leader as the follower receives it (V2V): its state, acceleration and the curvature of
// the path it drives (κ = 1/r on the report's circles).
struct LeaderState : VehicleState {
  double accel_mps2 = 0.0;
  double curvature_1pm = 0.0;
};

// Eq. (39): d = d_s + v_F t_s (Table 4: d_s = 5 m, t_s = 1 s). A reversing follower keeps the
// standstill distance (v_F < 0 counts as 0) so that d >= d_s > 0 always holds.
struct SpacingPolicy {
  double standstill_m = 5.0;
  double headway_s = 1.0;
  double distance_m(double follower_speed_mps) const {
    return standstill_m + (follower_speed_mps > 0.0 ? follower_speed_mps : 0.0) * headway_s;
  }
};

// The report's guard against v → 0 (§2.5.4): a measured speed with |v| < v_min is replaced before
// anything divides by it. The extracted text prints "0.1·sin(v_L)"; 0.1·sin(v) ≈ 0.1·v would make
// the division worse, so we read it as 0.1·sign(v), with sign(0) = +1: |result| >= v_min.
// Non-finite input gives v_min.
double guarded_speed(double speed_mps, double min_speed_mps = 0.1);

struct LookAhead {
  double spacing_m = 0.0;         // d of (39)
  double virtual_offset_m = 0.0;  // s = |LS| (signed: < 0 when turning right)
  double angle_rad = 0.0;         // γ of (40)
  Eigen::Vector2d virtual_point = Eigen::Vector2d::Zero();     // S of (41)
  Eigen::Vector2d look_ahead_point = Eigen::Vector2d::Zero();  // H of (41)
};

// (40)–(41). With κ = 1/r, s = √(d² + r²) − r (the right triangle OES of Fig. 18); we use the
// equivalent s = κd²/(1 + √(1 + κ²d²)), which has the right sign for κ < 0 and tends to 0 on a
// straight (κ = 0) without cancellation. S = L + s·[sin θ_L, −cos θ_L] with θ = φ + β.
LookAhead look_ahead(const LeaderState& leader, const VehicleState& follower,
                     const SpacingPolicy& spacing);

// (42) and (43): e = [z1, z2, e3, e4, e5, e6] with e6 = β_F,d − β_F for the desired slip β_F,d of
// the (learned) feedforward. `geometry` (optional) receives d, s, γ, S and H.
ErrorState tracking_errors(const LeaderState& leader, const VehicleState& follower,
                           double desired_slip_rad, const SpacingPolicy& spacing,
                           LookAhead* geometry = nullptr);

// The inverse of tracking_errors(): the follower state that has errors `e` against `leader`
// (used to place followers at a chosen initial error, and to check (42)–(43) by round trip).
VehicleState follower_from_errors(const LeaderState& leader, const ErrorState& e,
                                  double desired_slip_rad, const SpacingPolicy& spacing);

}  // namespace adpilot::follow
