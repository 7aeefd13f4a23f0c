// The speed-scheduled gain table in memory: bins [e_i, e_{i+1}) over the edges e_0 < ... < e_N; a
// speed below e_0 uses bin 0, one at or above e_N the last bin. gain_for_speed() returns the
// bin's learned gain if there is one, else K0 (or K̃0, 6 entries, with output feedback).
// The controller owns one and installs the gains it learns; runtime::GainStore adds the file.
// Lookups and set_learned are RT-safe (storage for every bin is allocated at construction).
#pragma once

#include <cstddef>
#include <vector>

namespace adpilot::control {

class GainSchedule {
 public:
  // Throws std::invalid_argument (setup time) unless edges has >= 2 strictly increasing finite
  // values and k0 is non-empty and finite; `owner` starts the message ("GainStore: ...").
  GainSchedule(std::vector<double> bin_edges_mps, std::vector<double> k0,
               const char* owner = "GainSchedule");

  std::size_t bin_count() const { return learned_.size(); }
  std::size_t gain_size() const { return k0_.size(); }
  const std::vector<double>& bin_edges_mps() const { return edges_mps_; }
  const std::vector<double>& k0() const { return k0_; }

  // Bin index for a speed [m/s]; NaN maps to bin 0.
  std::size_t bin_of(double speed_mps) const;
  // The gain row (gain_size() values) for a speed: learned for its bin, else K0. The reference
  // stays valid until the bin is set or cleared.
  const std::vector<double>& gain_for_speed(double speed_mps) const;
  const std::vector<double>& gain_for_bin(std::size_t bin) const;
  bool is_learned(std::size_t bin) const;

  // Installs a learned gain for a bin. Returns false (and changes nothing) for a bin out of
  // range, a wrong size, or a non-finite value. Copies into preallocated storage.
  bool set_learned(std::size_t bin, const double* gain, std::size_t size);
  void clear_learned(std::size_t bin);

 private:
  std::vector<double> edges_mps_;
  std::vector<double> k0_;
  std::vector<std::vector<double>> gains_;
  std::vector<bool> learned_;
};

}  // namespace adpilot::control
