// Observer for the lateral error state x = (x1, x2, x3, x4) of eqs. (1)–(2) with a model
// identified from the car's own data (learning issue, item 5): a linear Kalman filter on the
// discrete model (A_id, B_id) at the control sample time, driven by the steering actually
// applied and updated with the pose filter's x1, x3 and x4.
//
// Why: lateral_state() reads x2 = ẋ1 kinematically as v·sin ψ, which has no side slip. With
// cornering tyres the car's lateral velocity is not v·sin ψ: eq. (1)'s x2 row is
// ẋ2 = a22·x2 + a23·x3 + a24·x4 + b2·δ, so x2 is what the model says it must be for the x1 and
// x4 the sensors see. The observer gives x2 and x4 with that model; x1 and x3 stay the pose
// filter's (they are measured).
//
// x1 here is about a fixed reference (the map origin), not about the target lane's centre, so a
// lane change does not step the observer's state: A's first column is zero (eq. (1)), the
// dynamics do not depend on where x1 is measured from.
//
// Real-time: fixed-size Eigen, no allocation, never throws.
#pragma once

#include <Eigen/Core>

namespace adpilot::estimation {

struct LateralObserverConfig {
  // Process noise: what the model does not explain, as the standard deviation of the change per
  // sample of x2 (m/s) and x4 (rad/s) (disturbances, tyre nonlinearity, a wrong parameter).
  double x2_process_std_mps = 0.005;
  double x4_process_std_radps = 0.02;
  // Floors on the measurements' standard deviations (the pose filter's covariance can be
  // optimistic: its own model is kinematic, its outputs are correlated from tick to tick).
  double x1_min_std_m = 0.005;
  double x3_min_std_rad = 0.005;
  double x4_min_std_radps = 0.005;
  // At the start, x2 is the kinematic v·sin ψ, off by the side slip: this much is added to its
  // standard deviation so that the first updates can correct it.
  double x2_initial_std_mps = 0.05;
};

class LateralObserver {
 public:
  explicit LateralObserver(const LateralObserverConfig& config = {}) noexcept : config_(config) {}

  void reset() noexcept { initialised_ = false; }
  bool initialised() const noexcept { return initialised_; }

  // Starts at x with covariance p (the kinematic estimate's).
  void initialise(const Eigen::Vector4d& x, const Eigen::Matrix4d& p) noexcept;
  // One sample ahead: x ← A·x + B·u, u the steering applied over the sample (zero-order hold).
  void predict(const Eigen::Matrix4d& a, const Eigen::Vector4d& b, double u_rad) noexcept;
  // Measurement update with x1, x3, x4 of `measured` (x2 is not used) and their covariance
  // block of `covariance`. Returns false (state unchanged) when the innovation covariance is not
  // positive definite or the result is not finite.
  bool update(const Eigen::Vector4d& measured, const Eigen::Matrix4d& covariance) noexcept;

  const Eigen::Vector4d& x() const noexcept { return x_; }
  const Eigen::Matrix4d& covariance() const noexcept { return p_; }

 private:
  LateralObserverConfig config_;
  bool initialised_ = false;
  Eigen::Vector4d x_ = Eigen::Vector4d::Zero();
  Eigen::Matrix4d p_ = Eigen::Matrix4d::Zero();
};

}  // namespace adpilot::estimation
