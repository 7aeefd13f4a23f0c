// Planar pose filter for the car: an extended Kalman filter with a constant-speed /
// constant-turn-rate model, fed by Marvelmind position fixes (±2 cm, a few Hz to ~16 Hz) and
// IMU samples (yaw rate, optional fused heading, optional longitudinal acceleration), turned into
// the report's lateral error state x = [x1, x2, x3, x4] about the target lane's centre line
// (eq. (3)). Straight road along the map's X axis.
//
// Samples arrive with host receive times and may be missing or late: the filter predicts through
// gaps, replays a late sample into a short fixed-size history (out-of-sequence measurements),
// rejects samples older than that history, ignores invalid fixes, and reports the age of the last
// fix and a "fix stale" condition.
//
// Real-time: every per-sample and per-query function is allocation-free and never throws
// (fixed-size Eigen, fixed-size history); only the constructor validates and may throw.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace adpilot::estimation {

// Filter state s = [X (m), Y (m), ψ (rad), v (m/s), ω (rad/s)]: map-frame position of the
// Marvelmind hedgehog, heading measured from +X towards +Y, speed along the heading, yaw rate.
using StateVector = Eigen::Matrix<double, 5, 1>;
using StateCovariance = Eigen::Matrix<double, 5, 5>;
using LateralState = Eigen::Vector4d;
using LateralCovariance = Eigen::Matrix4d;

namespace state_index {
constexpr int kX = 0, kY = 1, kHeading = 2, kSpeed = 3, kYawRate = 4;
}

// How eq. (3) is read. See lateral_state() for why there is a choice.
enum class LateralConvention {
  kReportEq3,  // x1 = T_y − Y, x3 = ψ  (eq. (3) as printed)
  kModelYLeft  // x1 = Y − T_y, x3 = ψ  (Rajamani's e1: positive towards +Y, consistent with eq. (2)
               //                        in a right-handed map whose +Y is left of travel)
};

struct PoseFilterConfig {
  // Measurement noise (1σ).
  double position_std_m = 0.02;      // Marvelmind ±2 cm
  double yaw_rate_std_radps = 0.02;  // gyro Z after scaling (0.0175 dps/LSB plus vibration)
  double heading_std_rad = 0.05;     // fused IMU heading, when the daemon supplies it
  // Process noise: white-noise densities driving v̇, ω̇ and an extra position random walk that
  // absorbs side slip and hedgehog mounting offset during turns.
  double accel_noise_mps2 = 0.2;        // σ of v̇
  double yaw_accel_noise_radps2 = 0.5;  // σ of ω̇
  double position_walk_std_m = 0.003;   // m per √s
  // Initial uncertainty for the states a first fix does not observe.
  double initial_heading_rad = 0.0;  // along the road
  // The car is set down along its lane: ±0.1 rad (6°). A looser prior lets the first few
  // centimetres of a pull-away, seen through ±2 cm fixes, swing the heading by half a radian
  // (seed 10 of the learning study: −0.67 rad against a true −0.05 rad).
  double initial_heading_std_rad = 0.1;
  double initial_speed_std_mps = 1.0;
  double initial_yaw_rate_std_radps = 0.5;
  // Innovation gate on position fixes (squared Mahalanobis distance, 2 dof); 0 disables it.
  // 13.8 ≈ 99.9 %. After `max_consecutive_gated` rejected fixes in a row the filter re-initialises
  // its position from the next fix (a stuck gate must never lock the car out).
  double position_gate_chi2 = 13.8;
  int max_consecutive_gated = 5;
  // ... or as soon as the last accepted fix is this old (0: the count alone). The daemon sets
  // it to half of safety.position_stale_us: a run of gated fixes must never outlast the staleness
  // limit (five gated fixes at 16 Hz are 312 ms, more than the 300 ms default).
  std::int64_t max_gated_gap_us = 0;
  // Late (out-of-order) samples up to this far behind the newest one are replayed in order;
  // older ones are rejected. Bounded also by the history capacity (kHistoryCapacity samples).
  std::int64_t max_sample_lag_us = 250000;
  // "Fix stale" when the last accepted fix is older than this at query time.
  std::int64_t fix_stale_limit_us = 300000;
  // Prediction is integrated in steps no longer than this (accuracy over gaps).
  double max_predict_step_s = 0.02;
  LateralConvention lateral_convention = LateralConvention::kReportEq3;
  // +1 when the gyro's Z axis and the map's Z axis agree (ψ counter-clockwise seen from +Z),
  // −1 for a mirrored map (Marvelmind's "mirroring" bit) or an upside-down IMU.
  double gyro_z_sign = 1.0;
};

// Empty when valid, else a message naming the first offending field and its allowed range.
std::string validate(const PoseFilterConfig& config);

// Inputs, filled by the daemon from the Marvelmind parser's samples (estimation does not include
// drivers). Times are host microseconds on one monotonic clock; the daemon subtracts the
// device-reported latency from the receive time where it has one.
struct PositionFix {
  std::int64_t utime_us = 0;
  double x_m = 0.0, y_m = 0.0;
  bool valid = false;  // false for "failed to measure" frames: never used
};

struct ImuSample {
  std::int64_t utime_us = 0;
  double yaw_rate_radps = 0.0;  // gyro Z, before gyro_z_sign
  bool yaw_rate_valid = false;
  double heading_rad = 0.0;  // fused heading in the map frame (ψ convention), if available
  bool heading_valid = false;
  double accel_forward_mps2 = 0.0;  // body X acceleration, used as a known input to v
  bool accel_valid = false;
};

enum class SampleResult {
  kAccepted,        // applied in time order
  kReplayed,        // late, inserted into the history and the newer samples re-applied
  kInvalid,         // flagged not valid, or no usable field
  kNonFinite,       // NaN / Inf value or time
  kTooOld,          // older than the history / max_sample_lag_us: dropped
  kGated,           // failed the innovation gate
  kNotInitialised,  // IMU before the first fix: nothing to update yet
  kImplausible,     // refused before the filter: outside the map or unreachable
                    // (safety/fix_plausibility.hpp, checked by the daemon's controller)
};
const char* to_string(SampleResult r);

struct PoseFilterStats {
  std::uint64_t fixes_accepted = 0, fixes_invalid = 0, fixes_gated = 0, resets = 0;
  std::uint64_t imu_accepted = 0, imu_invalid = 0;
  std::uint64_t replayed = 0, too_old = 0, non_finite = 0;
};

// What the loop reads each tick: the filter's estimate predicted to the query time.
struct PoseEstimate {
  bool initialised = false;  // false until the first valid fix; nothing else is meaningful then
  std::int64_t utime_us = 0;
  StateVector state = StateVector::Zero();
  StateCovariance covariance = StateCovariance::Zero();
  double x_m = 0.0, y_m = 0.0, heading_rad = 0.0, speed_mps = 0.0, yaw_rate_radps = 0.0;
  double vx_mps = 0.0, vy_mps = 0.0;  // map-frame velocity
  std::int64_t fix_age_us = 0;        // query time − time of the last accepted fix
  bool fix_stale = true;              // no fix yet, or fix_age_us > fix_stale_limit_us
};

struct LateralEstimate {
  LateralState x = LateralState::Zero();
  LateralCovariance covariance = LateralCovariance::Zero();
};

// Eq. (3) with the target lane's centre line at Y = target_y_m and the road along +X.
//   kReportEq3:  x1 = T_y − Y, x2 = −Ẏ, x3 = ψ, x4 = ψ̇ (= ω).
//   kModelYLeft: x1 = Y − T_y, x2 = +Ẏ, x3 = ψ, x4 = ψ̇.
// Sign check: eq. (2)'s steady state (x2 = x4 = 0 rows, no steering) couples ẋ1 = x2 ≈ V_x·x3,
// i.e. heading towards the side where x1 grows. With Ẏ = v·sin ψ, eq. (3) as printed gives
// ẋ1 = −V_x·x3 instead: it matches eq. (2) only if +Y points to the right of travel while ψ is
// measured towards +Y (a mirrored map, as the report's Fig. 1 may be drawn). kModelYLeft is the
// model-consistent reading for a right-handed map with +Y left of travel. The default is the
// report's text; the daemon chooses per map, and model-based gains (K*, K0) need the consistent
// one. Ẏ = v·sin ψ + … is taken from the filter state (vy = v sin ψ), and the covariance is
// propagated through the Jacobian of this map.
LateralEstimate lateral_state(const PoseEstimate& estimate, double target_y_m,
                              LateralConvention convention);

class PoseFilter {
 public:
  static constexpr std::size_t kHistoryCapacity = 64;

  // Throws std::invalid_argument with validate()'s message when the config is invalid.
  explicit PoseFilter(const PoseFilterConfig& config);

  // Per-sample updates. Real-time safe: no allocation, no exceptions.
  SampleResult add_fix(const PositionFix& fix);
  SampleResult add_imu(const ImuSample& imu);

  // The estimate predicted (not updated) to `utime_us`; a query time before the newest sample
  // returns the newest posterior unpredicted. Real-time safe.
  PoseEstimate estimate(std::int64_t utime_us) const;

  // Forget everything (e.g. after a long stop); the next valid fix re-initialises.
  void reset();

  bool initialised() const { return initialised_; }
  std::int64_t newest_sample_utime_us() const { return core_.time_us; }
  const PoseFilterStats& stats() const { return stats_; }
  const PoseFilterConfig& config() const { return config_; }

 private:
  enum class Kind : std::uint8_t { kFix, kImu };
  struct Sample {
    Kind kind = Kind::kFix;
    PositionFix fix;
    ImuSample imu;
    std::int64_t utime_us() const { return kind == Kind::kFix ? fix.utime_us : imu.utime_us; }
  };
  // Everything a sample changes: restoring a Core and re-applying the newer samples replays
  // history exactly.
  struct Core {
    StateVector state = StateVector::Zero();
    StateCovariance covariance = StateCovariance::Zero();
    std::int64_t time_us = 0;      // time of `state`
    std::int64_t last_fix_us = 0;  // time of the last accepted fix
    double accel_input_mps2 = 0.0;
    int consecutive_gated = 0;
  };
  struct Entry {
    Sample sample;
    Core after;  // the filter after applying `sample` and everything before it
  };

  SampleResult add(const Sample& sample);
  SampleResult apply(const Sample& sample, bool count);  // to core_, sample not older than it
  SampleResult apply_fix(const PositionFix& fix, bool count);
  SampleResult apply_imu(const ImuSample& imu, bool count);
  void initialise_from(const PositionFix& fix);
  void push_history(const Sample& sample);
  Entry& at(std::size_t logical) { return history_[(head_ + logical) % kHistoryCapacity]; }
  const Entry& at(std::size_t logical) const {
    return history_[(head_ + logical) % kHistoryCapacity];
  }

  PoseFilterConfig config_;
  bool initialised_ = false;
  Core core_;
  PoseFilterStats stats_;
  // Ring of the newest samples with the posterior after each, oldest at head_; when non-empty
  // its newest entry's `after` equals core_.
  std::array<Entry, kHistoryCapacity> history_{};
  std::size_t head_ = 0, size_ = 0;
};

}  // namespace adpilot::estimation
