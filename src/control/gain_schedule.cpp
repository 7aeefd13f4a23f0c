// The in-memory gain schedule (control/gain_schedule.hpp).
#include "adpilot/control/gain_schedule.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace adpilot::control {

GainSchedule::GainSchedule(std::vector<double> bin_edges_mps, std::vector<double> k0,
                           const char* owner)
    : edges_mps_(std::move(bin_edges_mps)), k0_(std::move(k0)) {
  if (edges_mps_.size() < 2) {
    throw std::invalid_argument(std::string(owner) + ": need at least 2 speed bin edges");
  }
  for (std::size_t i = 0; i < edges_mps_.size(); ++i) {
    if (!std::isfinite(edges_mps_[i]) || (i > 0 && !(edges_mps_[i] > edges_mps_[i - 1]))) {
      throw std::invalid_argument(std::string(owner) +
                                  ": speed bin edges must be finite and strictly increasing");
    }
  }
  if (k0_.empty() ||
      !std::all_of(k0_.begin(), k0_.end(), [](double v) { return std::isfinite(v); })) {
    throw std::invalid_argument(std::string(owner) + ": K0 must be non-empty and finite");
  }
  const std::size_t bins = edges_mps_.size() - 1;
  gains_.assign(bins, k0_);
  learned_.assign(bins, false);
}

std::size_t GainSchedule::bin_of(double speed_mps) const {
  if (!(speed_mps >= edges_mps_[1])) {  // also NaN
    return 0;
  }
  const auto it = std::upper_bound(edges_mps_.begin(), edges_mps_.end(), speed_mps);
  const auto bin = static_cast<std::size_t>(it - edges_mps_.begin()) - 1;
  return std::min(bin, bin_count() - 1);
}

const std::vector<double>& GainSchedule::gain_for_speed(double speed_mps) const {
  return gain_for_bin(bin_of(speed_mps));
}

const std::vector<double>& GainSchedule::gain_for_bin(std::size_t bin) const {
  return bin < bin_count() && learned_[bin] ? gains_[bin] : k0_;
}

bool GainSchedule::is_learned(std::size_t bin) const {
  return bin < bin_count() && learned_[bin];
}

bool GainSchedule::set_learned(std::size_t bin, const double* gain, std::size_t size) {
  if (bin >= bin_count() || size != gain_size() || gain == nullptr) {
    return false;
  }
  for (std::size_t i = 0; i < size; ++i) {
    if (!std::isfinite(gain[i])) {
      return false;
    }
  }
  std::copy(gain, gain + size, gains_[bin].begin());
  learned_[bin] = true;
  return true;
}

void GainSchedule::clear_learned(std::size_t bin) {
  if (bin < bin_count()) {
    learned_[bin] = false;
    std::copy(k0_.begin(), k0_.end(), gains_[bin].begin());
  }
}

}  // namespace adpilot::control
