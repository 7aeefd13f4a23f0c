// The raw learning window while a speed bin collects (the input of the output-error
// identification, ident/output_error.hpp; file format in ident/raw_window.hpp): the steering
// actually applied with its time (u, held until the next), every accepted position fix as the
// lateral offset x1 from the tracked lane's centre (y), every gyro yaw-rate sample as x4 (r),
// and the speed estimate of each tick (v). The signs are those of the learner's state
// (estimation::lateral_state), so the window describes the same system the learner sees.
// Times are monotonic µs on the estimator's clock (fixes and IMU samples already mapped from the
// device clock).
//
// Fixed capacity, set at construction (the only allocation); recording, clearing and copying
// into another recorder of the same capacity are RT-safe. A sample beyond a series' capacity is
// counted in dropped() and not stored.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace adpilot::control {

struct WindowSample {
  std::int64_t utime_us = 0;
  double value = 0.0;
};

class WindowRecorder {
 public:
  // Room for `ticks` ticks (u and v), `fixes` position fixes and `gyro` yaw-rate samples.
  WindowRecorder(std::size_t ticks, std::size_t fixes, std::size_t gyro);
  // The capacity for a window of `samples` transitions at sample time `sample_time_s`: every
  // tick of the longest contiguous run (samples + 8), position fixes up to 50 Hz and gyro
  // samples up to 400 Hz (Marvelmind streams 1-25 Hz, the IMU ~100 Hz), each at least 4 per tick.
  static WindowRecorder for_window(int samples, double sample_time_s);

  class Series {
   public:
    std::size_t size() const noexcept { return size_; }
    std::size_t capacity() const noexcept { return data_.size(); }
    const WindowSample& operator[](std::size_t i) const noexcept { return data_[i]; }

   private:
    friend class WindowRecorder;
    explicit Series(std::size_t capacity) : data_(capacity) {}
    bool push(std::int64_t utime_us, double value) noexcept;
    void copy_from(const Series& other) noexcept;
    std::vector<WindowSample> data_;
    std::size_t size_ = 0;
  };

  // Starts a new window for `bin` about the lane centre `lane_centre_y_m`; drops what was there.
  void start(int bin, double lane_centre_y_m, std::int64_t start_us) noexcept;
  void stop() noexcept { active_ = false; }
  bool active() const noexcept { return active_; }
  int bin() const noexcept { return bin_; }
  double lane_centre_y_m() const noexcept { return lane_centre_y_m_; }
  std::int64_t start_us() const noexcept { return start_us_; }

  void add_steering(std::int64_t utime_us, double u_rad) noexcept {
    count(u_.push(utime_us, u_rad));
  }
  void add_offset(std::int64_t utime_us, double x1_m) noexcept { count(y_.push(utime_us, x1_m)); }
  void add_yaw_rate(std::int64_t utime_us, double x4_radps) noexcept {
    count(r_.push(utime_us, x4_radps));
  }
  void add_speed(std::int64_t utime_us, double v_mps) noexcept { count(v_.push(utime_us, v_mps)); }
  // Replaces the newest u (the applied value once the shell has written it).
  void set_last_steering(double u_rad) noexcept;

  const Series& u() const noexcept { return u_; }
  const Series& y() const noexcept { return y_; }
  const Series& r() const noexcept { return r_; }
  const Series& v() const noexcept { return v_; }
  std::size_t dropped() const noexcept { return dropped_; }
  int ticks() const noexcept { return static_cast<int>(u_.size()); }

  // This recorder becomes a copy of `other`, which must have the same capacities (else false,
  // nothing copied). RT-safe.
  bool copy_from(const WindowRecorder& other) noexcept;

 private:
  void count(bool stored) noexcept { dropped_ += stored ? 0U : 1U; }

  Series u_, y_, r_, v_;
  std::size_t dropped_ = 0;
  bool active_ = false;
  int bin_ = -1;
  double lane_centre_y_m_ = 0.0;
  std::int64_t start_us_ = 0;
};

}  // namespace adpilot::control
