// Extended Kalman filter for the car's planar pose from Marvelmind fixes and IMU samples, with
// out-of-sequence replay, and the map from pose to the lateral error state of eq. (3).
#include "adpilot/estimation/pose_filter.hpp"
#include "adpilot/math/constants.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

using adpilot::math::kPi;

namespace adpilot::estimation {
namespace {

constexpr int kMaxPredictSubsteps = 2000;

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);  // in [−π, π]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

bool finite(double v) {
  return std::isfinite(v);
}

void symmetrise(StateCovariance* p) {
  *p = 0.5 * (*p + p->transpose()).eval();
}

// One scalar measurement z = s(index) + noise, with the innovation already formed (wrapped for
// angles). Joseph form keeps P positive semi-definite under rounding.
void scalar_update(int index, double innovation, double variance, StateVector* s,
                   StateCovariance* p) {
  const double sv = (*p)(index, index) + variance;
  const StateVector k = p->col(index) / sv;
  *s += k * innovation;
  StateCovariance ikh = StateCovariance::Identity();
  ikh.col(index) -= k;
  *p = ikh * (*p) * ikh.transpose() + variance * k * k.transpose();
  symmetrise(p);
}

std::string field_error(const char* field, const char* range) {
  std::ostringstream out;
  out << "estimation." << field << " must be " << range;
  return out.str();
}

bool positive_finite(double v) {
  return finite(v) && v > 0.0;
}

// Integrates s and P over dt_s with the constant-speed / constant-turn-rate model (midpoint
// heading per substep) and continuous white-noise process noise on v̇, ω̇ and position.
void predict(const PoseFilterConfig& c, double accel_input_mps2, double dt_s, StateVector* s,
             StateCovariance* p) {
  using namespace state_index;
  if (!(dt_s > 0.0)) {
    return;
  }
  int n = static_cast<int>(std::ceil(dt_s / c.max_predict_step_s));
  n = n < 1 ? 1 : (n > kMaxPredictSubsteps ? kMaxPredictSubsteps : n);
  const double h = dt_s / n;
  const double qa = c.accel_noise_mps2 * c.accel_noise_mps2;
  const double qal = c.yaw_accel_noise_radps2 * c.yaw_accel_noise_radps2;
  const double qw = c.position_walk_std_m * c.position_walk_std_m;
  for (int i = 0; i < n; ++i) {
    const double v = (*s)(kSpeed);
    const double w = (*s)(kYawRate);
    const double psi_mid = (*s)(kHeading) + 0.5 * w * h;
    const double cm = std::cos(psi_mid), sm = std::sin(psi_mid);
    StateCovariance f = StateCovariance::Identity();
    f(kX, kHeading) = -v * h * sm;
    f(kX, kSpeed) = h * cm;
    f(kX, kYawRate) = -v * h * sm * 0.5 * h;
    f(kY, kHeading) = v * h * cm;
    f(kY, kSpeed) = h * sm;
    f(kY, kYawRate) = v * h * cm * 0.5 * h;
    f(kHeading, kYawRate) = h;

    (*s)(kX) += v * h * cm;
    (*s)(kY) += v * h * sm;
    (*s)(kHeading) = wrap_angle((*s)(kHeading) + w * h);
    (*s)(kSpeed) += accel_input_mps2 * h;

    // Continuous white noise: q·[h³/3, h²/2; h²/2, h] for each (integral, rate) pair, the speed
    // noise acting along the heading.
    StateCovariance q = StateCovariance::Zero();
    const Eigen::Vector2d d(cm, sm);
    q.block<2, 2>(kX, kX) = qa * h * h * h / 3.0 * d * d.transpose();
    q.block<2, 2>(kX, kX) += qw * h * Eigen::Matrix2d::Identity();
    q.block<2, 1>(kX, kSpeed) = qa * h * h / 2.0 * d;
    q.block<1, 2>(kSpeed, kX) = qa * h * h / 2.0 * d.transpose();
    q(kSpeed, kSpeed) = qa * h;
    q(kHeading, kHeading) = qal * h * h * h / 3.0;
    q(kHeading, kYawRate) = q(kYawRate, kHeading) = qal * h * h / 2.0;
    q(kYawRate, kYawRate) = qal * h;
    *p = f * (*p) * f.transpose() + q;
  }
  symmetrise(p);
}

}  // namespace

const char* to_string(SampleResult r) {
  switch (r) {
    case SampleResult::kAccepted:
      return "accepted";
    case SampleResult::kReplayed:
      return "replayed";
    case SampleResult::kInvalid:
      return "invalid";
    case SampleResult::kNonFinite:
      return "non-finite";
    case SampleResult::kTooOld:
      return "too old";
    case SampleResult::kGated:
      return "gated";
    case SampleResult::kNotInitialised:
      return "not initialised";
    case SampleResult::kImplausible:
      return "implausible";
  }
  return "unknown";
}

std::string validate(const PoseFilterConfig& c) {
  if (!positive_finite(c.position_std_m) || c.position_std_m > 1.0) {
    return field_error("position_std_m", "in (0, 1] m");
  }
  if (!positive_finite(c.yaw_rate_std_radps) || c.yaw_rate_std_radps > 1.0) {
    return field_error("yaw_rate_std_radps", "in (0, 1] rad/s");
  }
  if (!positive_finite(c.heading_std_rad) || c.heading_std_rad > kPi) {
    return field_error("heading_std_rad", "in (0, π] rad");
  }
  if (!positive_finite(c.accel_noise_mps2) || c.accel_noise_mps2 > 50.0) {
    return field_error("accel_noise_mps2", "in (0, 50] m/s²");
  }
  if (!positive_finite(c.yaw_accel_noise_radps2) || c.yaw_accel_noise_radps2 > 100.0) {
    return field_error("yaw_accel_noise_radps2", "in (0, 100] rad/s²");
  }
  if (!finite(c.position_walk_std_m) || c.position_walk_std_m < 0.0 ||
      c.position_walk_std_m > 1.0) {
    return field_error("position_walk_std_m", "in [0, 1] m/√s");
  }
  if (!finite(c.initial_heading_rad) || std::abs(c.initial_heading_rad) > kPi) {
    return field_error("initial_heading_rad", "in [−π, π] rad");
  }
  if (!positive_finite(c.initial_heading_std_rad) || c.initial_heading_std_rad > 2.0 * kPi) {
    return field_error("initial_heading_std_rad", "in (0, 2π] rad");
  }
  if (!positive_finite(c.initial_speed_std_mps) || c.initial_speed_std_mps > 20.0) {
    return field_error("initial_speed_std_mps", "in (0, 20] m/s");
  }
  if (!positive_finite(c.initial_yaw_rate_std_radps) || c.initial_yaw_rate_std_radps > 20.0) {
    return field_error("initial_yaw_rate_std_radps", "in (0, 20] rad/s");
  }
  if (!finite(c.position_gate_chi2) || c.position_gate_chi2 < 0.0 ||
      (c.position_gate_chi2 > 0.0 && c.position_gate_chi2 < 4.0)) {
    return field_error("position_gate_chi2", "0 (off) or in [4, ∞)");
  }
  if (c.max_consecutive_gated < 1 || c.max_consecutive_gated > 1000) {
    return field_error("max_consecutive_gated", "in [1, 1000]");
  }
  if (c.max_gated_gap_us < 0 || c.max_gated_gap_us > 60000000) {
    return field_error("max_gated_gap_us", "0 (off) or in (0, 60000000] us");
  }
  if (c.max_sample_lag_us < 0 || c.max_sample_lag_us > 5000000) {
    return field_error("max_sample_lag_us", "in [0, 5000000] µs");
  }
  if (c.fix_stale_limit_us <= 0 || c.fix_stale_limit_us > 60000000) {
    return field_error("fix_stale_limit_us", "in (0, 60000000] µs");
  }
  if (!finite(c.max_predict_step_s) || c.max_predict_step_s < 1e-4 || c.max_predict_step_s > 0.5) {
    return field_error("max_predict_step_s", "in [0.0001, 0.5] s");
  }
  if (c.lateral_convention != LateralConvention::kReportEq3 &&
      c.lateral_convention != LateralConvention::kModelYLeft) {
    return field_error("lateral_convention", "report_eq3 or model_y_left");
  }
  if (c.gyro_z_sign != 1.0 && c.gyro_z_sign != -1.0) {
    return field_error("gyro_z_sign", "+1 or −1");
  }
  return {};
}

LateralEstimate lateral_state(const PoseEstimate& e, double target_y_m,
                              LateralConvention convention) {
  using namespace state_index;
  const double sign = convention == LateralConvention::kReportEq3 ? -1.0 : 1.0;
  const double psi = e.state(kHeading), v = e.state(kSpeed);
  const double vy = v * std::sin(psi);
  LateralEstimate out;
  // eq. (3): Y = T_y − x1 (kReportEq3) so x1 = T_y − Y and x2 = ẋ1 = −Ẏ (T_y fixed for the
  // manoeuvre); x3 = ψ − ψ_des with ψ_des = 0 on a road along +X; x4 = ψ̇ = ω.
  out.x << sign * (e.state(kY) - target_y_m), sign * vy, psi, e.state(kYawRate);
  Eigen::Matrix<double, 4, 5> j = Eigen::Matrix<double, 4, 5>::Zero();
  j(0, kY) = sign;
  j(1, kHeading) = sign * v * std::cos(psi);
  j(1, kSpeed) = sign * std::sin(psi);
  j(2, kHeading) = 1.0;
  j(3, kYawRate) = 1.0;
  out.covariance = j * e.covariance * j.transpose();
  return out;
}

PoseFilter::PoseFilter(const PoseFilterConfig& config) : config_(config) {
  const std::string error = validate(config);
  if (!error.empty()) {
    throw std::invalid_argument(error);
  }
}

void PoseFilter::reset() {
  initialised_ = false;
  core_ = Core{};
  head_ = 0;
  size_ = 0;
}

SampleResult PoseFilter::add_fix(const PositionFix& fix) {
  Sample s;
  s.kind = Kind::kFix;
  s.fix = fix;
  return add(s);
}

SampleResult PoseFilter::add_imu(const ImuSample& imu) {
  Sample s;
  s.kind = Kind::kImu;
  s.imu = imu;
  return add(s);
}

void PoseFilter::initialise_from(const PositionFix& fix) {
  using namespace state_index;
  core_ = Core{};
  core_.state << fix.x_m, fix.y_m, config_.initial_heading_rad, 0.0, 0.0;
  const double sp = config_.position_std_m * config_.position_std_m;
  core_.covariance.diagonal() << sp, sp,
      config_.initial_heading_std_rad * config_.initial_heading_std_rad,
      config_.initial_speed_std_mps * config_.initial_speed_std_mps,
      config_.initial_yaw_rate_std_radps * config_.initial_yaw_rate_std_radps;
  core_.time_us = fix.utime_us;
  core_.last_fix_us = fix.utime_us;
  initialised_ = true;
}

void PoseFilter::push_history(const Sample& sample) {
  if (size_ == kHistoryCapacity) {
    head_ = (head_ + 1) % kHistoryCapacity;
    --size_;
  }
  Entry& e = at(size_);
  e.sample = sample;
  e.after = core_;
  ++size_;
}

SampleResult PoseFilter::add(const Sample& sample) {
  const bool is_fix = sample.kind == Kind::kFix;
  const bool values_finite =
      is_fix ? finite(sample.fix.x_m) && finite(sample.fix.y_m)
             : (!sample.imu.yaw_rate_valid || finite(sample.imu.yaw_rate_radps)) &&
                   (!sample.imu.heading_valid || finite(sample.imu.heading_rad)) &&
                   (!sample.imu.accel_valid || finite(sample.imu.accel_forward_mps2));
  if (is_fix && !sample.fix.valid) {
    ++stats_.fixes_invalid;
    return SampleResult::kInvalid;
  }
  if (!is_fix && !sample.imu.yaw_rate_valid && !sample.imu.heading_valid &&
      !sample.imu.accel_valid) {
    ++stats_.imu_invalid;
    return SampleResult::kInvalid;
  }
  if (!values_finite) {
    ++stats_.non_finite;
    return SampleResult::kNonFinite;
  }
  if (!initialised_) {
    if (!is_fix) {
      return SampleResult::kNotInitialised;
    }
    initialise_from(sample.fix);
    ++stats_.fixes_accepted;
    push_history(sample);
    return SampleResult::kAccepted;
  }

  const std::int64_t t = sample.utime_us();
  if (t >= core_.time_us) {
    const SampleResult r = apply(sample, true);
    if (r == SampleResult::kAccepted || r == SampleResult::kGated) {
      push_history(sample);  // a gated fix changes the gate counter, so it is history too
    }
    return r;
  }

  // Late: find the newest entry not newer than the sample, rewind to it, apply, replay the rest.
  std::size_t i = size_;
  for (std::size_t k = size_; k-- > 0;) {
    if (at(k).after.time_us <= t) {
      i = k;
      break;
    }
  }
  if (core_.time_us - t > config_.max_sample_lag_us || i == size_) {
    ++stats_.too_old;
    return SampleResult::kTooOld;
  }
  const Core newest = core_;
  core_ = at(i).after;
  const SampleResult r = apply(sample, true);
  if (r != SampleResult::kAccepted) {
    core_ = newest;  // a rejected late sample leaves no trace
    return r;
  }
  // Insert after logical index i, dropping the oldest entry when full (it may be entry i itself:
  // its posterior is already in core_).
  std::size_t pos = i + 1;
  if (size_ == kHistoryCapacity) {
    head_ = (head_ + 1) % kHistoryCapacity;
    --size_;
    --pos;
  }
  for (std::size_t k = size_; k > pos; --k) {
    at(k) = at(k - 1);
  }
  ++size_;
  at(pos).sample = sample;
  at(pos).after = core_;
  for (std::size_t k = pos + 1; k < size_; ++k) {
    apply(at(k).sample, false);
    at(k).after = core_;
  }
  ++stats_.replayed;
  return SampleResult::kReplayed;
}

SampleResult PoseFilter::apply(const Sample& sample, bool count) {
  return sample.kind == Kind::kFix ? apply_fix(sample.fix, count) : apply_imu(sample.imu, count);
}

SampleResult PoseFilter::apply_fix(const PositionFix& fix, bool count) {
  using namespace state_index;
  predict(config_, core_.accel_input_mps2, 1e-6 * static_cast<double>(fix.utime_us - core_.time_us),
          &core_.state, &core_.covariance);
  core_.time_us = fix.utime_us;

  const double r = config_.position_std_m * config_.position_std_m;
  const Eigen::Vector2d y(fix.x_m - core_.state(kX), fix.y_m - core_.state(kY));
  const Eigen::Matrix2d s = core_.covariance.block<2, 2>(kX, kX) + r * Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d s_inv = s.inverse();
  const double nis = y.dot(s_inv * y);
  if (config_.position_gate_chi2 > 0.0 && !(nis <= config_.position_gate_chi2)) {
    const bool gap_too_long = config_.max_gated_gap_us > 0 &&
                              fix.utime_us - core_.last_fix_us >= config_.max_gated_gap_us;
    if (core_.consecutive_gated < config_.max_consecutive_gated && !gap_too_long) {
      ++core_.consecutive_gated;
      if (count) {
        ++stats_.fixes_gated;
      }
      return SampleResult::kGated;
    }
    // The gate has refused too many fixes in a row, or for too long: trust the sensor, keep
    // heading and rates but re-open their uncertainty.
    const double sp = r;
    core_.state(kX) = fix.x_m;
    core_.state(kY) = fix.y_m;
    StateCovariance p = StateCovariance::Zero();
    p.diagonal() << sp, sp, config_.initial_heading_std_rad * config_.initial_heading_std_rad,
        config_.initial_speed_std_mps * config_.initial_speed_std_mps,
        config_.initial_yaw_rate_std_radps * config_.initial_yaw_rate_std_radps;
    core_.covariance = p;
    core_.consecutive_gated = 0;
    core_.last_fix_us = fix.utime_us;
    if (count) {
      ++stats_.resets;
      ++stats_.fixes_accepted;
    }
    return SampleResult::kAccepted;
  }
  const Eigen::Matrix<double, 5, 2> k = core_.covariance.leftCols<2>() * s_inv;
  core_.state += k * y;
  core_.state(kHeading) = wrap_angle(core_.state(kHeading));
  StateCovariance ikh = StateCovariance::Identity();
  ikh.leftCols<2>() -= k;
  core_.covariance = ikh * core_.covariance * ikh.transpose() + r * k * k.transpose();
  symmetrise(&core_.covariance);
  core_.consecutive_gated = 0;
  core_.last_fix_us = fix.utime_us;
  if (count) {
    ++stats_.fixes_accepted;
  }
  return SampleResult::kAccepted;
}

SampleResult PoseFilter::apply_imu(const ImuSample& imu, bool count) {
  using namespace state_index;
  predict(config_, core_.accel_input_mps2, 1e-6 * static_cast<double>(imu.utime_us - core_.time_us),
          &core_.state, &core_.covariance);
  core_.time_us = imu.utime_us;
  if (imu.yaw_rate_valid) {
    const double z = config_.gyro_z_sign * imu.yaw_rate_radps;
    scalar_update(kYawRate, z - core_.state(kYawRate),
                  config_.yaw_rate_std_radps * config_.yaw_rate_std_radps, &core_.state,
                  &core_.covariance);
  }
  if (imu.heading_valid) {
    scalar_update(kHeading, wrap_angle(imu.heading_rad - core_.state(kHeading)),
                  config_.heading_std_rad * config_.heading_std_rad, &core_.state,
                  &core_.covariance);
  }
  core_.state(kHeading) = wrap_angle(core_.state(kHeading));
  if (imu.accel_valid) {
    core_.accel_input_mps2 = imu.accel_forward_mps2;
  }
  if (count) {
    ++stats_.imu_accepted;
  }
  return SampleResult::kAccepted;
}

PoseEstimate PoseFilter::estimate(std::int64_t utime_us) const {
  using namespace state_index;
  PoseEstimate e;
  e.initialised = initialised_;
  e.utime_us = utime_us;
  if (!initialised_) {
    e.fix_age_us = std::numeric_limits<std::int64_t>::max();
    e.fix_stale = true;
    return e;
  }
  e.state = core_.state;
  e.covariance = core_.covariance;
  if (utime_us > core_.time_us) {
    predict(config_, core_.accel_input_mps2, 1e-6 * static_cast<double>(utime_us - core_.time_us),
            &e.state, &e.covariance);
  }
  e.x_m = e.state(kX);
  e.y_m = e.state(kY);
  e.heading_rad = e.state(kHeading);
  e.speed_mps = e.state(kSpeed);
  e.yaw_rate_radps = e.state(kYawRate);
  e.vx_mps = e.speed_mps * std::cos(e.heading_rad);
  e.vy_mps = e.speed_mps * std::sin(e.heading_rad);
  e.fix_age_us = utime_us > core_.last_fix_us ? utime_us - core_.last_fix_us : 0;
  e.fix_stale = e.fix_age_us > config_.fix_stale_limit_us;
  return e;
}

}  // namespace adpilot::estimation
