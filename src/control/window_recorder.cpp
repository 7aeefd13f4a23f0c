// The raw learning window (control/window_recorder.hpp).
#include "adpilot/control/window_recorder.hpp"

#include <algorithm>
#include <cmath>

namespace adpilot::control {

WindowRecorder::WindowRecorder(std::size_t ticks, std::size_t fixes, std::size_t gyro)
    : u_(ticks), y_(fixes), r_(gyro), v_(ticks) {}

WindowRecorder WindowRecorder::for_window(int samples, double sample_time_s) {
  // + 8: the first rows of output feedback only fill z's history (N = 2), and slack.
  const auto ticks = static_cast<std::size_t>(std::max(samples, 1)) + 8;
  const auto per_tick = [sample_time_s](double rate_hz) {
    return std::max<std::size_t>(4, static_cast<std::size_t>(std::ceil(sample_time_s * rate_hz)));
  };
  return WindowRecorder(ticks, ticks * per_tick(50.0), ticks * per_tick(400.0));
}

bool WindowRecorder::Series::push(std::int64_t utime_us, double value) noexcept {
  if (size_ >= data_.size()) {
    return false;
  }
  data_[size_].utime_us = utime_us;
  data_[size_].value = value;
  ++size_;
  return true;
}

void WindowRecorder::Series::copy_from(const Series& other) noexcept {
  std::copy(other.data_.begin(), other.data_.begin() + static_cast<std::ptrdiff_t>(other.size_),
            data_.begin());
  size_ = other.size_;
}

void WindowRecorder::start(int bin, double lane_centre_y_m, std::int64_t start_us) noexcept {
  u_.size_ = y_.size_ = r_.size_ = v_.size_ = 0;
  dropped_ = 0;
  active_ = true;
  bin_ = bin;
  lane_centre_y_m_ = lane_centre_y_m;
  start_us_ = start_us;
}

void WindowRecorder::set_last_steering(double u_rad) noexcept {
  if (u_.size_ > 0) {
    u_.data_[u_.size_ - 1].value = u_rad;
  }
}

bool WindowRecorder::copy_from(const WindowRecorder& other) noexcept {
  if (u_.capacity() != other.u_.capacity() || y_.capacity() != other.y_.capacity() ||
      r_.capacity() != other.r_.capacity() || v_.capacity() != other.v_.capacity()) {
    return false;
  }
  u_.copy_from(other.u_);
  y_.copy_from(other.y_);
  r_.copy_from(other.r_);
  v_.copy_from(other.v_);
  dropped_ = other.dropped_;
  active_ = other.active_;
  bin_ = other.bin_;
  lane_centre_y_m_ = other.lane_centre_y_m_;
  start_us_ = other.start_us_;
  return true;
}

}  // namespace adpilot::control
