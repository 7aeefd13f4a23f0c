// Exploration (probing) noise η_k for Algorithm 2, step 1: a sum of sinusoids with frequencies
// and phases drawn from a seeded RNG, as in the report (§2.2.4.2). Each input channel gets its
// own frequencies. Frequencies must lie below the Nyquist limit π/t_s, or they alias.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace adpilot::adp {

struct ExplorationConfig {
  double amplitude = 0.1;         // peak |η| in input units (the sum is divided by `count`)
  double omega_min_rad_s = 0.5;   // lowest frequency drawn
  double omega_max_rad_s = 30.0;  // highest frequency drawn; < π/t_s
  int count = 10;                 // number of sinusoids per channel, 1..kMaxSinusoids
  std::uint64_t seed = 1;
};

// Empty when valid for sample time `sample_time_s`, else a message naming the field and range.
std::string validate(const ExplorationConfig& config, double sample_time_s);

class SumOfSinusoids {
 public:
  static constexpr int kMaxSinusoids = 64;
  static constexpr int kMaxChannels = 4;

  // Throws std::invalid_argument when the config is invalid (see validate()) or channels is
  // outside 1..kMaxChannels.
  SumOfSinusoids(const ExplorationConfig& config, double sample_time_s, int channels = 1);

  // η for `channel` at step k: (amplitude / count)·Σᵢ sin(ωᵢ·k·t_s + φᵢ). Real-time safe.
  double value(int channel, long k) const;

  int channels() const { return channels_; }

 private:
  ExplorationConfig config_;
  double sample_time_s_;
  int channels_;
  std::array<std::array<double, kMaxSinusoids>, kMaxChannels> omega_{};
  std::array<std::array<double, kMaxSinusoids>, kMaxChannels> phase_{};
};

}  // namespace adpilot::adp
