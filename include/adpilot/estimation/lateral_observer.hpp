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
// With the steering servo in the identified model (model::ServoLateralModel, τ·δ̇ = u − δ) the
// road wheel's angle δ is a fifth state: z = (x, δ), predicted with the 5-state ZOH (F, G). The
// filter always carries z; a 4-state model is the 5-state one with δ = u (F = [[A, 0], [0, 0]],
// G = [B; 1]), which gives exactly the 4-state filter on x.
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
  // δ with the servo: it starts at the applied steering with this σ, and the servo's model is
  // taken as this good per sample.
  double delta_initial_std_rad = 0.05;
  double delta_process_std_rad = 0.002;
};

class LateralObserver {
 public:
  explicit LateralObserver(const LateralObserverConfig& config = {}) noexcept : config_(config) {}

  void reset() noexcept { initialised_ = false; }
  bool initialised() const noexcept { return initialised_; }

  using Matrix5 = Eigen::Matrix<double, 5, 5>;
  using Vector5 = Eigen::Matrix<double, 5, 1>;

  // Starts at x with covariance p (the kinematic estimate's) and the road wheel at delta_rad.
  void initialise(const Eigen::Vector4d& x, const Eigen::Matrix4d& p,
                  double delta_rad = 0.0) noexcept;
  // One sample ahead: x ← A·x + B·u, u the steering applied over the sample (zero-order hold).
  void predict(const Eigen::Matrix4d& a, const Eigen::Vector4d& b, double u_rad) noexcept;
  // The same with the servo: z ← F·z + G·u.
  void predict(const Matrix5& f, const Vector5& g, double u_rad) noexcept;
  // Measurement update with x1, x3, x4 of `measured` (x2 is not used) and their covariance
  // block of `covariance`. Returns false (state unchanged) when the innovation covariance is not
  // positive definite or the result is not finite.
  bool update(const Eigen::Vector4d& measured, const Eigen::Matrix4d& covariance) noexcept;

  Eigen::Vector4d x() const noexcept { return z_.head<4>(); }
  Eigen::Matrix4d covariance() const noexcept { return p_.topLeftCorner<4, 4>(); }
  double delta_rad() const noexcept { return z_(4); }

 private:
  void predict_z(const Matrix5& f, const Vector5& g, double u_rad) noexcept;

  LateralObserverConfig config_;
  bool initialised_ = false;
  Vector5 z_ = Vector5::Zero();
  Matrix5 p_ = Matrix5::Zero();
};

}  // namespace adpilot::estimation
