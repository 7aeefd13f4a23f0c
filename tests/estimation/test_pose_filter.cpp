// Tests of the pose filter against analytic trajectories (a constant turn and the report's
// lane change of one 0.3 m lane), with seeded Marvelmind-like noise: accuracy against the raw
// measurement noise, consistency with the filter's own covariance (NEES), gaps, late and
// out-of-order samples, invalid fixes, staleness, the gate, and allocation-freedom.
#include <catch2/catch.hpp>

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/estimation/pose_filter.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/math/random.hpp"

using adpilot::math::kPi;

namespace est = adpilot::estimation;
using adpilot::math::Random;

namespace {

struct Truth {
  double x_m, y_m, heading_rad, speed_mps, yaw_rate_radps;
};
using Trajectory = std::function<Truth(double t_s)>;

// Circle of radius r at speed v, starting at the origin heading +X (turning left).
Trajectory constant_turn(double v, double r) {
  return [v, r](double t) {
    const double w = v / r;
    return Truth{r * std::sin(w * t), r * (1.0 - std::cos(w * t)), w * t, v, w};
  };
}

// Lane change along +X at forward speed vx: Y(X) = (w/2)(1 − cos(π(X − x0)/L)) on [x0, x0 + L],
// flat before and after. Everything follows analytically from X(t) = vx·t.
Trajectory lane_change(double vx, double width, double x0, double length) {
  return [=](double t) {
    const double x = vx * t;
    double y = 0.0, dy = 0.0, ddy = 0.0;
    if (x >= x0 + length) {
      y = width;
    } else if (x > x0) {
      const double a = kPi * (x - x0) / length;
      y = 0.5 * width * (1.0 - std::cos(a));
      dy = 0.5 * width * kPi / length * std::sin(a);
      ddy = 0.5 * width * (kPi / length) * (kPi / length) * std::cos(a);
    }
    const double heading = std::atan(dy);
    const double speed = vx * std::sqrt(1.0 + dy * dy);
    const double yaw_rate = ddy * vx / (1.0 + dy * dy);  // d/dt atan(dy/dx(X(t)))
    return Truth{x, y, heading, speed, yaw_rate};
  };
}

est::StateVector truth_state(const Truth& t) {
  est::StateVector s;
  s << t.x_m, t.y_m, t.heading_rad, t.speed_mps, t.yaw_rate_radps;
  return s;
}

std::int64_t us(double t_s) {
  return static_cast<std::int64_t>(std::llround(t_s * 1e6));
}

struct RunStats {
  double rms_cross_track_m = 0.0, rms_along_track_m = 0.0;
  double rms_position_m = 0.0, rms_heading_rad = 0.0, rms_speed_mps = 0.0, rms_yaw_rate = 0.0;
  double mean_nees = 0.0;           // 5-dof state NEES, averaged over ticks
  double frac_within_3sigma = 0.0;  // fraction of (tick, component) with |err| ≤ 3σ
  double rms_x1 = 0.0, rms_x2 = 0.0, rms_x3 = 0.0, rms_x4 = 0.0;
  double rms_raw_fix_m = 0.0;  // raw fix error, for comparison
  int ticks = 0;
};

struct Sensors {
  double fix_rate_hz = 10.0;
  double imu_rate_hz = 100.0;
  double fix_std_m = 0.02;
  double gyro_std_radps = 0.02;
  double duration_s = 10.0;
  double warmup_s = 2.0;
  double tick_s = 0.083;  // the controller's t_s
  std::uint64_t seed = 1;
};

// Feeds fixes and IMU samples in time order, queries at every control tick after the warm-up and
// compares with the truth, including the lateral state for a target lane at Y = target_y.
RunStats run(const Trajectory& traj, const Sensors& sn, const est::PoseFilterConfig& cfg,
             double target_y) {
  est::PoseFilter f(cfg);
  Random rng(sn.seed);
  const std::int64_t fix_dt = us(1.0 / sn.fix_rate_hz), imu_dt = us(1.0 / sn.imu_rate_hz),
                     tick_dt = us(sn.tick_s), end = us(sn.duration_s);
  std::int64_t next_fix = 0, next_imu = imu_dt / 2, next_tick = us(sn.warmup_s);
  RunStats r;
  double raw2 = 0.0;
  int fixes = 0;
  double w_in = 0.0;
  while (next_tick <= end) {
    const std::int64_t t = std::min(next_fix, std::min(next_imu, next_tick));
    const Truth tr = traj(1e-6 * static_cast<double>(t));
    if (t == next_fix) {
      est::PositionFix fx{t, tr.x_m + sn.fix_std_m * rng.normal(),
                          tr.y_m + sn.fix_std_m * rng.normal(), true};
      raw2 += std::pow(fx.x_m - tr.x_m, 2) + std::pow(fx.y_m - tr.y_m, 2);
      ++fixes;
      REQUIRE(f.add_fix(fx) == est::SampleResult::kAccepted);
      next_fix += fix_dt;
    } else if (t == next_imu) {
      est::ImuSample imu;
      imu.utime_us = t;
      imu.yaw_rate_radps = tr.yaw_rate_radps + sn.gyro_std_radps * rng.normal();
      imu.yaw_rate_valid = true;
      REQUIRE(f.add_imu(imu) == est::SampleResult::kAccepted);
      next_imu += imu_dt;
    } else {
      const est::PoseEstimate e = f.estimate(t);
      REQUIRE(e.initialised);
      REQUIRE_FALSE(e.fix_stale);
      est::StateVector err = e.state - truth_state(tr);
      err(2) = std::remainder(err(2), 2.0 * kPi);
      r.rms_position_m += err(0) * err(0) + err(1) * err(1);
      const double along = err(0) * std::cos(tr.heading_rad) + err(1) * std::sin(tr.heading_rad);
      const double cross = -err(0) * std::sin(tr.heading_rad) + err(1) * std::cos(tr.heading_rad);
      r.rms_along_track_m += along * along;
      r.rms_cross_track_m += cross * cross;
      r.rms_heading_rad += err(2) * err(2);
      r.rms_speed_mps += err(3) * err(3);
      r.rms_yaw_rate += err(4) * err(4);
      r.mean_nees += err.dot(e.covariance.ldlt().solve(err));
      for (int i = 0; i < 5; ++i) {
        w_in += std::abs(err(i)) <= 3.0 * std::sqrt(e.covariance(i, i)) ? 1.0 : 0.0;
      }
      const est::LateralEstimate lat =
          est::lateral_state(e, target_y, est::LateralConvention::kReportEq3);
      // Truth by eq. (3): x1 = T_y − Y, x2 = −Ẏ, x3 = ψ, x4 = ψ̇.
      const double x1 = target_y - tr.y_m, x2 = -tr.speed_mps * std::sin(tr.heading_rad),
                   x3 = tr.heading_rad, x4 = tr.yaw_rate_radps;
      r.rms_x1 += std::pow(lat.x(0) - x1, 2);
      r.rms_x2 += std::pow(lat.x(1) - x2, 2);
      r.rms_x3 += std::pow(std::remainder(lat.x(2) - x3, 2 * kPi), 2);
      r.rms_x4 += std::pow(lat.x(3) - x4, 2);
      ++r.ticks;
      next_tick += tick_dt;
    }
  }
  const double n = r.ticks;
  r.rms_position_m = std::sqrt(r.rms_position_m / n);
  r.rms_along_track_m = std::sqrt(r.rms_along_track_m / n);
  r.rms_cross_track_m = std::sqrt(r.rms_cross_track_m / n);
  r.rms_heading_rad = std::sqrt(r.rms_heading_rad / n);
  r.rms_speed_mps = std::sqrt(r.rms_speed_mps / n);
  r.rms_yaw_rate = std::sqrt(r.rms_yaw_rate / n);
  r.mean_nees /= n;
  r.frac_within_3sigma = w_in / (5.0 * n);
  r.rms_x1 = std::sqrt(r.rms_x1 / n);
  r.rms_x2 = std::sqrt(r.rms_x2 / n);
  r.rms_x3 = std::sqrt(r.rms_x3 / n);
  r.rms_x4 = std::sqrt(r.rms_x4 / n);
  r.rms_raw_fix_m = std::sqrt(raw2 / fixes);
  return r;
}

void print(const char* name, const RunStats& r) {
  std::printf(
      "%s: ticks %d, rms pos %.4f m (raw fix %.4f m; along %.4f, cross %.4f), heading %.4f rad, "
      "speed %.4f m/s, "
      "yaw rate %.4f rad/s, mean NEES %.2f (5 dof), within 3σ %.3f; lateral rms x1 %.4f m, "
      "x2 %.4f m/s, x3 %.4f rad, x4 %.4f rad/s\n",
      name, r.ticks, r.rms_position_m, r.rms_raw_fix_m, r.rms_along_track_m, r.rms_cross_track_m,
      r.rms_heading_rad, r.rms_speed_mps, r.rms_yaw_rate, r.mean_nees, r.frac_within_3sigma,
      r.rms_x1, r.rms_x2, r.rms_x3, r.rms_x4);
}

}  // namespace

TEST_CASE("constant turn: estimate well below the fix noise and consistent with its covariance",
          "[estimation]") {
  const est::PoseFilterConfig cfg;
  const RunStats r = run(constant_turn(0.5, 1.5), Sensors{}, cfg, 0.3);
  print("constant turn", r);
  // Raw 2-D fix error is √2·2 cm ≈ 2.8 cm; the filter must do much better.
  CHECK(r.rms_raw_fix_m == Approx(0.02 * std::sqrt(2.0)).epsilon(0.15));
  // Cross-track (what the lateral controller sees) is well below the 2 cm per-axis noise;
  // along-track is limited by the speed, observed only through the fixes (no accel input here).
  CHECK(r.rms_cross_track_m < 0.3 * 0.02);
  CHECK(r.rms_along_track_m < 0.02);
  CHECK(r.rms_position_m < 0.65 * r.rms_raw_fix_m);
  CHECK(r.rms_heading_rad < 0.05);
  CHECK(r.rms_speed_mps < 0.05);
  CHECK(r.rms_yaw_rate < 0.02);
  // NEES: for a consistent filter E[NEES] = 5. The default process noise is deliberately
  // generous (the real car accelerates and slips), so the filter is conservative: accept
  // 0.2× … 2× the dof (the ticks are strongly correlated, so a χ² bound on the mean is not
  // meaningful), and ≥ 97 % of all component errors within their own 3σ.
  CHECK(r.mean_nees > 5.0 * 0.2);
  CHECK(r.mean_nees < 5.0 * 2.0);
  CHECK(r.frac_within_3sigma > 0.97);
}

TEST_CASE("lane change: lateral error state x1..x4 of eq. (3) tracks the truth", "[estimation]") {
  const est::PoseFilterConfig cfg;
  Sensors sn;
  sn.duration_s = 12.0;
  // 0.5 m/s along X, one 0.3 m lane over 1.5 m starting at X = 1.5 m (t = 3 s … 6 s).
  const RunStats r = run(lane_change(0.5, 0.3, 1.5, 1.5), sn, cfg, 0.3);
  print("lane change", r);
  CHECK(r.rms_x1 < 0.5 * 0.02);  // well below the 2 cm fix noise
  CHECK(r.rms_x2 < 0.03);
  CHECK(r.rms_x3 < 0.05);
  CHECK(r.rms_x4 < 0.03);
  CHECK(r.mean_nees < 10.0);
  CHECK(r.frac_within_3sigma > 0.97);
}

TEST_CASE("lane change at 4 Hz fixes and noisier gyro still beats the raw fixes", "[estimation]") {
  const est::PoseFilterConfig cfg;
  Sensors sn;
  sn.fix_rate_hz = 4.0;
  sn.gyro_std_radps = 0.05;
  sn.seed = 99;
  sn.duration_s = 12.0;
  est::PoseFilterConfig c = cfg;
  c.yaw_rate_std_radps = 0.05;
  const RunStats r = run(lane_change(0.5, 0.3, 1.5, 1.5), sn, c, 0.3);
  print("lane change 4 Hz", r);
  CHECK(r.rms_x1 < 0.8 * 0.02);
  CHECK(r.mean_nees < 10.0);
  CHECK(r.frac_within_3sigma > 0.95);
}

TEST_CASE("missing fixes: the filter predicts through the gap and its covariance grows",
          "[estimation]") {
  const est::PoseFilterConfig cfg;
  est::PoseFilter f(cfg);
  Random rng(5);
  const Trajectory traj = constant_turn(0.5, 2.0);
  // 5 s of fixes at 10 Hz and IMU at 100 Hz, then 1 s with IMU only, then fixes again.
  const std::int64_t gap_start = us(5.0), gap_end = us(6.0);
  double last_trace = 0.0, trace_at_gap_start = 0.0;
  for (std::int64_t t = 0; t <= us(7.0); t += 10000) {
    const Truth tr = traj(1e-6 * static_cast<double>(t));
    est::ImuSample imu;
    imu.utime_us = t;
    imu.yaw_rate_radps = tr.yaw_rate_radps + 0.02 * rng.normal();
    imu.yaw_rate_valid = true;
    if (t > 0) {
      REQUIRE(f.add_imu(imu) == est::SampleResult::kAccepted);
    }
    const bool in_gap = t > gap_start && t < gap_end;
    if (t % 100000 == 0 && !in_gap) {
      REQUIRE(f.add_fix({t, tr.x_m + 0.02 * rng.normal(), tr.y_m + 0.02 * rng.normal(), true}) ==
              est::SampleResult::kAccepted);
    }
    const est::PoseEstimate e = f.estimate(t);
    const double trace = e.covariance.block<2, 2>(0, 0).trace();
    if (in_gap) {
      CHECK(trace >= last_trace);  // monotone growth without fixes
      const double err = std::hypot(e.x_m - tr.x_m, e.y_m - tr.y_m);
      CHECK(err < 3.0 * std::sqrt(trace) + 1e-3);  // still predicting, within its own σ
    }
    if (t == gap_end - 10000) {
      std::printf("gap: position σ before %.4f m, at the end of a 1 s gap %.4f m, age %lld µs\n",
                  std::sqrt(trace_at_gap_start), std::sqrt(trace),
                  static_cast<long long>(e.fix_age_us));
      CHECK(e.fix_age_us == gap_end - 10000 - gap_start);
    }
    if (t == gap_start) {
      trace_at_gap_start = trace;
    }
    last_trace = trace;
  }
  const est::PoseEstimate e = f.estimate(us(7.0));
  const Truth tr = traj(7.0);
  CHECK(std::hypot(e.x_m - tr.x_m, e.y_m - tr.y_m) < 0.02);
  CHECK(std::sqrt(e.covariance.block<2, 2>(0, 0).trace()) < 0.02);
}

TEST_CASE("query between samples predicts forward without changing the filter", "[estimation]") {
  est::PoseFilter f(est::PoseFilterConfig{});
  const Trajectory traj = constant_turn(0.5, 2.0);
  for (std::int64_t t = 0; t <= us(3.0); t += 50000) {
    const Truth tr = traj(1e-6 * static_cast<double>(t));
    f.add_fix({t, tr.x_m, tr.y_m, true});
    est::ImuSample imu;
    imu.utime_us = t;
    imu.yaw_rate_radps = tr.yaw_rate_radps;
    imu.yaw_rate_valid = true;
    f.add_imu(imu);
  }
  const est::PoseEstimate now = f.estimate(us(3.0));
  const est::PoseEstimate ahead = f.estimate(us(3.2));
  const Truth tr = traj(3.2);
  CHECK(std::hypot(ahead.x_m - tr.x_m, ahead.y_m - tr.y_m) < 0.01);
  CHECK(ahead.covariance(0, 0) > now.covariance(0, 0));
  CHECK(f.newest_sample_utime_us() == us(3.0));
  // A query before the newest sample returns the newest posterior.
  CHECK(f.estimate(us(2.0)).state == now.state);
}

namespace {

// A lane-change feed with 100 Hz IMU and 10 Hz fixes whose timestamps lie `fix_delay_us` before
// they are delivered (latency-compensated receive times).
struct Event {
  bool is_fix;
  est::PositionFix fix;
  est::ImuSample imu;
};

// `traj` is built by the caller (a std::function of this size allocates).
template <typename Visit>
void feed(const Trajectory& traj, std::int64_t fix_delay_us, std::uint64_t seed, Visit&& visit) {
  Random rng(seed);
  std::int64_t pending_time = -1;
  est::PositionFix pending{};
  for (std::int64_t t = 0; t <= us(6.0); t += 10000) {
    const Truth tr = traj(1e-6 * static_cast<double>(t));
    if (t % 100000 == 0 && t < us(6.0)) {
      pending = {t, tr.x_m + 0.02 * rng.normal(), tr.y_m + 0.02 * rng.normal(), true};
      pending_time = t == 0 ? 0 : t + fix_delay_us;  // the first fix initialises on time
    }
    if (t > 0) {
      est::ImuSample imu;
      imu.utime_us = t;
      imu.yaw_rate_radps = tr.yaw_rate_radps + 0.02 * rng.normal();
      imu.yaw_rate_valid = true;
      visit(Event{false, {}, imu});
    }
    if (pending_time >= 0 && pending_time <= t) {
      visit(Event{true, pending, {}});
      pending_time = -1;
    }
  }
}

}  // namespace

TEST_CASE("late fixes are replayed in time order: same result as an in-order feed",
          "[estimation]") {
  const Trajectory traj = lane_change(0.5, 0.3, 0.5, 1.5);
  est::PoseFilter in_order(est::PoseFilterConfig{}), late(est::PoseFilterConfig{});
  int replayed = 0;
  feed(traj, 0, 3,
       [&](const Event& e) { e.is_fix ? in_order.add_fix(e.fix) : in_order.add_imu(e.imu); });
  feed(traj, 60000, 3, [&](const Event& e) {
    if (e.is_fix) {
      const est::SampleResult r = late.add_fix(e.fix);
      CHECK((r == est::SampleResult::kReplayed || r == est::SampleResult::kAccepted));
      replayed += r == est::SampleResult::kReplayed ? 1 : 0;
    } else {
      CHECK(late.add_imu(e.imu) == est::SampleResult::kAccepted);
    }
  });
  CHECK(replayed == 59);  // every fix but the first (0.1 s … 5.9 s), each 60 ms late
  CHECK(late.stats().replayed == 59u);
  const est::PoseEstimate a = in_order.estimate(us(6.0)), b = late.estimate(us(6.0));
  CHECK((a.state - b.state).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((a.covariance - b.covariance).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("samples older than the lag limit or the history are rejected and change nothing",
          "[estimation]") {
  est::PoseFilterConfig cfg;
  cfg.max_sample_lag_us = 100000;
  est::PoseFilter f(cfg);
  for (std::int64_t t = 0; t <= us(1.0); t += 10000) {
    f.add_fix({t, 0.5 * 1e-6 * static_cast<double>(t), 0.0, true});
  }
  const est::PoseEstimate before = f.estimate(us(1.0));
  CHECK(f.add_fix({us(0.85), 5.0, 5.0, true}) == est::SampleResult::kTooOld);  // 150 ms late
  est::ImuSample imu;
  imu.utime_us = us(0.5);
  imu.yaw_rate_valid = true;
  CHECK(f.add_imu(imu) == est::SampleResult::kTooOld);
  CHECK(f.stats().too_old == 2u);
  CHECK(f.estimate(us(1.0)).state == before.state);
  // Within the lag limit but older than the 64-entry history (100 fixes were fed at 10 ms).
  cfg.max_sample_lag_us = 5000000;
  est::PoseFilter g(cfg);
  for (std::int64_t t = 0; t <= us(1.0); t += 10000) {
    g.add_fix({t, 0.0, 0.0, true});
  }
  CHECK(g.add_fix({us(0.3), 0.0, 0.0, true}) == est::SampleResult::kTooOld);
  CHECK(g.add_fix({us(0.995), 0.0, 0.0, true}) == est::SampleResult::kReplayed);
}

TEST_CASE("fixes flagged not valid and non-finite samples are never used", "[estimation]") {
  est::PoseFilter clean(est::PoseFilterConfig{}), dirty(est::PoseFilterConfig{});
  // Before any valid fix: an invalid one must not initialise the filter.
  CHECK(dirty.add_fix({0, 100.0, 100.0, false}) == est::SampleResult::kInvalid);
  CHECK_FALSE(dirty.initialised());
  est::ImuSample early;
  early.utime_us = 0;
  early.yaw_rate_valid = true;
  CHECK(dirty.add_imu(early) == est::SampleResult::kNotInitialised);
  Random rng(11);
  for (std::int64_t t = 0; t <= us(2.0); t += 100000) {
    const est::PositionFix good{t, 0.5 * 1e-6 * static_cast<double>(t) + 0.02 * rng.normal(),
                                0.02 * rng.normal(), true};
    clean.add_fix(good);
    dirty.add_fix(good);
    // Garbage with the valid flag clear (the device sends a frame on every failed measurement).
    CHECK(dirty.add_fix({t + 50000, 7.0, -3.0, false}) == est::SampleResult::kInvalid);
    CHECK(dirty.add_fix({t + 50000, std::nan(""), 0.0, true}) == est::SampleResult::kNonFinite);
    est::ImuSample bad;
    bad.utime_us = t + 50000;
    bad.yaw_rate_radps = INFINITY;
    bad.yaw_rate_valid = true;
    CHECK(dirty.add_imu(bad) == est::SampleResult::kNonFinite);
    est::ImuSample none;
    none.utime_us = t + 50000;
    CHECK(dirty.add_imu(none) == est::SampleResult::kInvalid);
  }
  CHECK(dirty.stats().fixes_invalid == 22u);
  CHECK(dirty.stats().non_finite == 42u);
  CHECK(dirty.estimate(us(2.0)).state == clean.estimate(us(2.0)).state);
  CHECK(dirty.estimate(us(2.0)).covariance == clean.estimate(us(2.0)).covariance);
}

TEST_CASE("fix age and the stale flag follow the configured limit", "[estimation]") {
  est::PoseFilterConfig cfg;
  cfg.fix_stale_limit_us = 300000;
  est::PoseFilter f(cfg);
  CHECK(f.estimate(0).fix_stale);  // no fix yet
  CHECK_FALSE(f.estimate(0).initialised);
  f.add_fix({us(1.0), 0.0, 0.0, true});
  // IMU samples keep arriving but do not refresh the fix age.
  for (std::int64_t t = us(1.01); t <= us(1.5); t += 10000) {
    est::ImuSample imu;
    imu.utime_us = t;
    imu.yaw_rate_valid = true;
    f.add_imu(imu);
  }
  // An invalid fix does not refresh it either.
  f.add_fix({us(1.2), 0.0, 0.0, false});
  CHECK(f.estimate(us(1.0)).fix_age_us == 0);
  CHECK(f.estimate(us(1.3)).fix_age_us == 300000);
  CHECK_FALSE(f.estimate(us(1.3)).fix_stale);
  CHECK(f.estimate(us(1.3) + 1).fix_stale);
  f.add_fix({us(1.6), 0.0, 0.0, true});
  CHECK_FALSE(f.estimate(us(1.7)).fix_stale);
  CHECK(f.estimate(us(1.7)).fix_age_us == 100000);
}

TEST_CASE("the innovation gate rejects a jump, then re-initialises after repeated rejections",
          "[estimation]") {
  est::PoseFilterConfig cfg;
  cfg.max_consecutive_gated = 3;
  est::PoseFilter f(cfg);
  for (std::int64_t t = 0; t <= us(2.0); t += 100000) {
    f.add_fix({t, 0.0, 0.0, true});
  }
  CHECK(f.add_fix({us(2.1), 1.0, 0.0, true}) == est::SampleResult::kGated);
  CHECK(f.add_fix({us(2.2), 0.0, 0.0, true}) == est::SampleResult::kAccepted);  // counter reset
  // The car was moved by hand: three rejections, then the fourth fix is taken as the truth.
  for (int i = 0; i < 3; ++i) {
    CHECK(f.add_fix({us(2.3 + 0.1 * i), 2.0, 1.0, true}) == est::SampleResult::kGated);
  }
  CHECK(f.add_fix({us(2.6), 2.0, 1.0, true}) == est::SampleResult::kAccepted);
  CHECK(f.stats().resets == 1u);
  CHECK(f.stats().fixes_gated == 4u);
  const est::PoseEstimate e = f.estimate(us(2.6));
  CHECK(e.x_m == Approx(2.0));
  CHECK(e.y_m == Approx(1.0));
}

TEST_CASE("the gate also gives up once the last accepted fix is max_gated_gap_us old",
          "[estimation]") {
  // Fixes at 16 Hz (62.5 ms), all far off after a jump: with the count alone (5) the sixth is
  // taken, 375 ms after the last accepted one; with a 150 ms limit the third (187.5 ms) is.
  for (const std::int64_t gap_us : {std::int64_t{0}, std::int64_t{150000}}) {
    INFO("max_gated_gap_us " << gap_us);
    est::PoseFilterConfig cfg;
    cfg.max_consecutive_gated = 5;
    cfg.max_gated_gap_us = gap_us;
    est::PoseFilter f(cfg);
    std::int64_t t = 0;
    for (; t <= us(2.0); t += 62500) {
      REQUIRE(f.add_fix({t, 0.0, 0.0, true}) == est::SampleResult::kAccepted);
    }
    const std::int64_t last_accepted = t - 62500;
    int gated = 0;
    while (f.add_fix({t, 3.0, 1.0, true}) == est::SampleResult::kGated) {
      ++gated;
      t += 62500;
      REQUIRE(gated < 10);
    }
    const int expected = gap_us == 0 ? 5 : static_cast<int>((gap_us + 62500 - 1) / 62500) - 1;
    CHECK(gated == expected);  // 5 by the count; 2 by the age (the third is 187.5 ms >= 150 ms)
    CHECK(t - last_accepted == (expected + 1) * 62500);
    CHECK(f.stats().resets == 1u);
  }
}

TEST_CASE("lateral state follows eq. (3) and the chosen convention", "[estimation]") {
  est::PoseEstimate e;
  e.initialised = true;
  e.state << 3.0, 0.1, 0.2, 0.5, 0.3;  // Y = 0.1 below a target at 0.3, heading +0.2 rad
  e.covariance = est::StateCovariance::Identity() * 1e-4;
  const est::LateralEstimate r = est::lateral_state(e, 0.3, est::LateralConvention::kReportEq3);
  CHECK(r.x(0) == Approx(0.2));                   // x1 = T_y − Y
  CHECK(r.x(1) == Approx(-0.5 * std::sin(0.2)));  // x2 = −Ẏ
  CHECK(r.x(2) == Approx(0.2));                   // x3 = ψ
  CHECK(r.x(3) == Approx(0.3));                   // x4 = ψ̇
  CHECK(0.3 - r.x(0) == Approx(e.state(1)));      // Y = T_y − x1
  CHECK(r.covariance(0, 0) == Approx(1e-4));
  CHECK(r.covariance(1, 1) ==
        Approx(1e-4 * (std::pow(0.5 * std::cos(0.2), 2) + std::pow(std::sin(0.2), 2))));
  const est::LateralEstimate m = est::lateral_state(e, 0.3, est::LateralConvention::kModelYLeft);
  CHECK(m.x(0) == Approx(-0.2));
  CHECK(m.x(1) == Approx(0.5 * std::sin(0.2)));
  CHECK(m.x(2) == Approx(0.2));
}

TEST_CASE("fused heading and the gyro sign are used", "[estimation]") {
  est::PoseFilterConfig cfg;
  cfg.gyro_z_sign = -1.0;
  est::PoseFilter f(cfg);
  f.add_fix({0, 0.0, 0.0, true});
  est::ImuSample imu;
  imu.utime_us = 10000;
  imu.heading_rad = 0.4;
  imu.heading_valid = true;
  imu.yaw_rate_radps = -0.25;  // mirrored gyro: +0.25 rad/s in the map's ψ sense
  imu.yaw_rate_valid = true;
  for (int i = 0; i < 50; ++i) {
    imu.utime_us += 10000;
    imu.heading_rad += 0.25 * 0.01;
    f.add_imu(imu);
  }
  const est::PoseEstimate e = f.estimate(imu.utime_us);
  CHECK(e.yaw_rate_radps == Approx(0.25).margin(0.01));
  CHECK(e.heading_rad == Approx(imu.heading_rad).margin(0.02));
}

TEST_CASE("per-sample updates, replays and queries do not allocate", "[estimation]") {
  const Trajectory traj = lane_change(0.5, 0.3, 0.5, 1.5);
  est::PoseFilter f(est::PoseFilterConfig{});
  f.add_fix({0, 0.0, 0.0, true});
  std::size_t allocations = 0;
  {
    adpilot::alloc::AllocationCounter guard;
    feed(traj, 60000, 8, [&](const Event& e) {
      if (e.is_fix) {
        f.add_fix(e.fix);
        f.add_fix({e.fix.utime_us, 0.0, 0.0, false});
      } else {
        f.add_imu(e.imu);
      }
      const est::PoseEstimate p = f.estimate(e.is_fix ? e.fix.utime_us : e.imu.utime_us);
      const est::LateralEstimate l = est::lateral_state(p, 0.3, est::LateralConvention::kReportEq3);
      (void)l;
    });
    allocations = guard.count();
  }
  CHECK(f.stats().replayed > 50u);
  CHECK(allocations == 0u);
}

TEST_CASE("config validation names the field and its range", "[estimation]") {
  CHECK(est::validate(est::PoseFilterConfig{}).empty());
  est::PoseFilterConfig c;
  c.position_std_m = 0.0;
  CHECK(est::validate(c).find("position_std_m") != std::string::npos);
  CHECK(est::validate(c).find("(0, 1]") != std::string::npos);
  c = {};
  c.fix_stale_limit_us = 0;
  CHECK(est::validate(c).find("fix_stale_limit_us") != std::string::npos);
  c = {};
  c.gyro_z_sign = 0.5;
  CHECK(est::validate(c).find("gyro_z_sign") != std::string::npos);
  c = {};
  c.accel_noise_mps2 = std::nan("");
  CHECK(est::validate(c).find("accel_noise_mps2") != std::string::npos);
  c = {};
  c.max_sample_lag_us = -1;
  CHECK(est::validate(c).find("max_sample_lag_us") != std::string::npos);
  CHECK_THROWS_AS(est::PoseFilter(c), std::invalid_argument);
}

TEST_CASE("a late sample just after the oldest entry of a full history is replayed",
          "[estimation]") {
  est::PoseFilterConfig cfg;
  cfg.max_sample_lag_us = 5000000;
  est::PoseFilter f(cfg);
  // 100 fixes at 10 ms: the 64-entry history holds 0.36 s … 0.99 s.
  for (std::int64_t t = 0; t <= us(0.99); t += 10000) {
    f.add_fix({t, 0.0, 0.0, true});
  }
  est::ImuSample imu;
  imu.utime_us = us(0.365);
  imu.yaw_rate_radps = 0.1;
  imu.yaw_rate_valid = true;
  CHECK(f.add_imu(imu) == est::SampleResult::kReplayed);
  imu.utime_us = us(0.355);  // the entry it would follow has just been dropped
  CHECK(f.add_imu(imu) == est::SampleResult::kTooOld);
  CHECK(std::isfinite(f.estimate(us(1.0)).state.sum()));
  CHECK(f.estimate(us(1.0)).yaw_rate_radps > 0.0);
}

TEST_CASE("forward acceleration from the IMU is used as a known input to the speed",
          "[estimation]") {
  // Straight line from rest with a = 0.5 m/s²: X = a t²/2.
  est::PoseFilter with(est::PoseFilterConfig{}), without(est::PoseFilterConfig{});
  Random rng(21);
  double err_with = 0.0, err_without = 0.0;
  int n = 0;
  for (std::int64_t t = 0; t <= us(3.0); t += 10000) {
    const double ts = 1e-6 * static_cast<double>(t);
    if (t % 100000 == 0) {
      const est::PositionFix fx{t, 0.25 * ts * ts + 0.02 * rng.normal(), 0.02 * rng.normal(), true};
      with.add_fix(fx);
      without.add_fix(fx);
    }
    est::ImuSample imu;
    imu.utime_us = t;
    imu.accel_forward_mps2 = 0.5 + 0.05 * rng.normal();
    imu.accel_valid = true;
    imu.yaw_rate_radps = 0.02 * rng.normal();
    imu.yaw_rate_valid = true;
    with.add_imu(imu);
    imu.accel_valid = false;
    without.add_imu(imu);
    if (ts >= 1.0) {
      err_with += std::pow(with.estimate(t).speed_mps - 0.5 * ts, 2);
      err_without += std::pow(without.estimate(t).speed_mps - 0.5 * ts, 2);
      ++n;
    }
  }
  err_with = std::sqrt(err_with / n);
  err_without = std::sqrt(err_without / n);
  std::printf("accelerating: rms speed error %.4f m/s with accel input, %.4f m/s without\n",
              err_with, err_without);
  CHECK(err_with < 0.5 * err_without);
}
