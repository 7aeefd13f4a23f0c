// The simulated car's departures from the fitted lateral model of eqs. (1)–(2) (runtime::
// SimEffects holds their configuration): the Fiala tyre force, the plant's servo and tyre
// settings, and the seeded random processes of the sensors and the disturbances — a first-order
// Gauss–Markov process, the gyro's drifting bias, the Marvelmind fix dropouts and the lateral
// disturbances. Each process draws from its own math::Random stream, so switching one on never
// changes another's sequence. Pure and allocation-free: real-time safe.
#pragma once

#include <cstdint>

#include "adpilot/math/random.hpp"

namespace adpilot::sim {

inline constexpr double kGravityMps2 = 9.80665;  // standard gravity (ISO 80000-3)

// Seeds of the effects' own streams: sim.seed XOR a tag (the position noise uses sim.seed, the
// gyro noise sim.seed ^ 0xA5A5A5A5DEADBEEF, as before the effects existed).
namespace stream {
inline constexpr std::uint64_t kGyroBias = 0x6A09E667F3BCC908ULL;
inline constexpr std::uint64_t kDropout = 0xBB67AE8584CAA73BULL;
inline constexpr std::uint64_t kGust = 0x3C6EF372FE94F82BULL;
inline constexpr std::uint64_t kRoughness = 0xA54FF53A5F1D36F1ULL;
}  // namespace stream

enum class TyreModel : std::uint8_t { kLinear, kFiala };

// What SimVehicle integrates besides eqs. (1)–(2). Defaults: none (the linear model exactly).
struct PlantEffects {
  double servo_time_constant_s = 0.0;  // 0 = the road wheel follows the command at once
  TyreModel tyre = TyreModel::kLinear;
  double friction_mu = 0.8;  // Fiala only
};

// Additive disturbances held over one physics step: a side force on the body (N, + = left) and
// a yaw acceleration (rad/s², + = counter-clockwise). How they enter eqs. (1)–(2): vehicle.hpp.
struct LateralDisturbance {
  double force_n = 0.0;
  double yaw_accel_radps2 = 0.0;
};

// Lateral force of one tyre by the Fiala brush model (Pacejka, Tire and Vehicle Dynamics, §3.2,
// the brush model with a parabolic pressure distribution), in the sign convention of eqs.
// (1)–(2): F = C·tan α for small slip. With θ = C/(3μF_z) and λ = θ·|tan α|:
//   F = C·tan α·(1 − λ + λ²/3)
//     = C·tan α·(1 − |tan α|·C/(3μF_z) + tan²α·C²/(27μ²F_z²))   for λ < 1,
//   F = μF_z·sign(α)                                              for λ ≥ 1 (full sliding).
// Equivalently μF_z·(1 − (1 − λ)³)·sign(α): continuous with a zero slope at λ = 1. Derivation
// (contact patch [−a, a], leading edge at +a, pressure q(x) = 3F_z/(4a)·(1 − x²/a²), bristle
// stiffness c_p per length, C = 2c_p·a²): a bristle entering at +a is deflected (a − x)·tan α
// and adheres while c_p(a − x)|tan α| ≤ μq(x), i.e. for a + x ≥ 2a·λ; behind that point it
// slides at μq(x). The adhesion zone gives C|tan α|(1 − λ)², the sliding zone
// μF_z(3λ² − 2λ³); their sum is the expression above. `tan_slip` is tan α (the linear slip of
// eqs. (1)–(2), vehicle.hpp); `normal_load_n` F_z > 0, `mu` > 0.
double fiala_lateral_force(double tan_slip, double cornering_n_per_rad, double mu,
                           double normal_load_n) noexcept;

// The static normal load of one tyre: half the axle's share of m·g, the front axle carrying
// l_r/(l_f + l_r) and the rear l_f/(l_f + l_r).
double front_tyre_load_n(double mass_kg, double cg_to_front_m, double cg_to_rear_m) noexcept;
double rear_tyre_load_n(double mass_kg, double cg_to_front_m, double cg_to_rear_m) noexcept;

// A first-order Gauss–Markov process with stationary σ and time constant τ, sampled exactly:
// e ← φ·e + σ·√(1 − φ²)·n with φ = exp(−Δt/τ) and n standard normal (the exact step of
// τ·ė = −e + white noise: the innovation variance σ²(1 − φ²) keeps Var e = σ², and the
// autocorrelation at lag Δt is φ); the first sample is drawn from the stationary law N(0, σ²).
// τ = 0: white, e = σ·n each sample.
class GaussMarkov {
 public:
  GaussMarkov() = default;
  GaussMarkov(double sigma, double time_constant_s) noexcept
      : sigma_(sigma), tau_(time_constant_s) {}
  double step(double dt_s, math::Random& rng) noexcept;
  double value() const noexcept { return value_; }

 private:
  double sigma_ = 0.0, tau_ = 0.0;
  double value_ = 0.0;
  bool started_ = false;
};

// The gyro's bias: b(t) = b0 + σ_w·W(t) with W a standard Wiener process, sampled at the IMU
// times (the first sample is b0, each later one adds σ_w·√Δt·n), so Var b(t) = σ_w²·t.
class GyroBias {
 public:
  GyroBias(double bias_radps, double walk_radps_per_sqrt_s, std::uint64_t seed) noexcept
      : bias_(bias_radps), walk_(walk_radps_per_sqrt_s), rng_(seed ^ stream::kGyroBias) {}
  // The bias at the next sample, dt_s after the previous one (ignored for the first).
  double sample(double dt_s) noexcept;

 private:
  double bias_, walk_;
  math::Random rng_;
  bool started_ = false;
};

// Which Marvelmind fixes are lost: each fix outside a burst starts a dropout with probability p
// (one uniform draw per fix, always); a dropout loses that fix and, with burst_s > 0, every fix
// measured before its start + burst_s.
class FixDropout {
 public:
  FixDropout(double probability, double burst_s, std::uint64_t seed) noexcept
      : probability_(probability), burst_s_(burst_s), rng_(seed ^ stream::kDropout) {}
  bool enabled() const noexcept { return probability_ > 0.0; }
  // Whether the fix measured at t_s (increasing from call to call) is lost.
  bool drop(double t_s) noexcept;

 private:
  double probability_, burst_s_;
  math::Random rng_;
  bool in_burst_ = false;
  double burst_end_s_ = 0.0;
};

// The lateral disturbances of the physics steps: a Gauss–Markov side force (σ_F, τ_F) and the
// floor's white yaw acceleration, normal with σ = σ_r/√(Δt·t_s) over a step of Δt, so that the
// yaw-rate change it alone causes over one control period t_s has σ_r whatever the physics step
// (a continuous white yaw acceleration of spectral density σ_r²/t_s, held per step).
class DisturbanceSource {
 public:
  DisturbanceSource(double gust_n, double gust_time_constant_s, double roughness_radps,
                    double control_period_s, std::uint64_t seed) noexcept;
  bool enabled() const noexcept { return gust_n_ > 0.0 || roughness_radps_ > 0.0; }
  // The disturbance of the next physics step of dt_s (all zero, no draws, when disabled).
  const LateralDisturbance& advance(double dt_s) noexcept;
  const LateralDisturbance& current() const noexcept { return current_; }

 private:
  double gust_n_, roughness_radps_, control_period_s_;
  GaussMarkov gust_;
  math::Random gust_rng_, roughness_rng_;
  LateralDisturbance current_;
};

}  // namespace adpilot::sim
