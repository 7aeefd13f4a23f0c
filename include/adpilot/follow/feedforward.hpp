// Phase one of Algorithm 6: the feedforward (38) learned from input-state data by least squares,
// eqs. (52)–(61). The lateral model (36) is written in the basis Φ_f = [ω/v, ω, ω/v²],
// Φ_g = [1, 1/v]: f̂_l = W_f Φ_f (W_f = σ̂_fᵀ, 2×3) and vect(ĝ_l) = W_g Φ_g (W_g = σ̂_gᵀ, 4×2,
// column-major vect). The reduced model (34) lies exactly in this span:
// W_f = [[λ1, 0, 0], [0, −1, θ1]], W_g = [[λ3, 0], [0, θ3], [λ2, 0], [0, θ2]].
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "adpilot/follow/basis.hpp"
#include "adpilot/model/single_track.hpp"

namespace adpilot::follow {

// [vect(σ_fᵀ); vect(σ_gᵀ)] has 2·3 + 4·2 = 14 entries.
constexpr int kFeedforwardUnknowns = 2 * kFeatureF + 4 * kFeatureG;
using FeedforwardRow = Eigen::Matrix<double, 2, kFeedforwardUnknowns>;

// The integrand of one block row of Λ in (56): [Φ_fᵀ ⊗ I2, Φ_gᵀ ⊗ [u2, β] ⊗ I2] at (v, ω, β, δ).
// RT-safe.
FeedforwardRow feedforward_regressor(double speed_mps, double yaw_rate_radps, double slip_rad,
                                     double steering_rad);

// f̂_l and ĝ_l of (59) and the feedforward (61). RT-safe.
struct LateralModelEstimate {
  Eigen::Matrix<double, 2, kFeatureF> wf = Eigen::Matrix<double, 2, kFeatureF>::Zero();
  Eigen::Matrix<double, 4, kFeatureG> wg = Eigen::Matrix<double, 4, kFeatureG>::Zero();

  Eigen::Vector2d f(double speed_mps, double yaw_rate_radps) const;
  Eigen::Matrix2d g(double speed_mps) const;
  // (61): [û_2,d, β̂_F,d] = −ĝ_l⁻¹(v_L) f̂_l(v_L, ω_L), v_L guarded. False (outputs untouched)
  // when ĝ_l is singular or the result is not finite.
  bool feedforward(double leader_speed_mps, double leader_yaw_rate_radps, double* steering_rad,
                   double* slip_rad) const;
  // The exact (34) in this basis (used for the model-based reference and in tests).
  static LateralModelEstimate from_coefficients(const model::ReducedCoefficients& c);
};

struct FeedforwardFit {
  bool ok = false;
  std::string message;
  LateralModelEstimate model;
  int intervals = 0;
  int rank = 0;               // numerical rank of the column-equilibrated Λ
  double condition = 0.0;     // its 2-norm condition number (Assumption 1 in practice)
  double residual_rms = 0.0;  // RMS of Λ·σ̂ − Ξ
};

// Collects the rows of (55) and solves (58). Storage is reserved at construction (setup).
class FeedforwardLearner {
 public:
  explicit FeedforwardLearner(int max_intervals);

  // One sampling interval: Δ[ω, β] over [t_k, t_k+1] (a row pair of Ξ) and the integral of
  // feedforward_regressor() over it (a row pair of Λ). False when full or not finite.
  bool add_interval(const Eigen::Vector2d& delta_yaw_rate_slip, const FeedforwardRow& integral);
  int intervals() const { return count_; }
  void clear() { count_ = 0; }

  // Least squares (58) on the column-equilibrated data by truncated SVD: singular values below
  // `relative_threshold`·σ_max count as zero and those directions get no weight (minimum norm).
  // Needed in practice: within 0.5 s the speed barely changes, so ω/v, ω, ω/v² (and 1, 1/v) are
  // nearly collinear; the plain solution (58) then fits the data but extrapolates wildly as soon
  // as v moves away from the training speed. Needs at least 7 intervals.
  FeedforwardFit solve(double relative_threshold = 1e-10) const;

 private:
  int count_ = 0;
  Eigen::MatrixXd lambda_;
  Eigen::VectorXd xi_;
};

}  // namespace adpilot::follow
