// Output-error identification of the lateral model of eqs. (1)–(2) from one raw learning window
//: the applied steering u (known exactly), the position fixes y = x1 and the
// gyro samples r = x4, each at its own time.
//
// For a candidate parameter vector θ (cornering stiffness C_f = C_r by default; C_f, C_r, I_z
// and the steering servo's time constant τ on request) the continuous model (Ac(θ), Bc(θ)) of eq.
// (1) is simulated from u with a zero-order hold between u rows, on a substep grid (`substeps` per
// t_s, each step the exact ZOH exp([[Ac, Bc], [0, 0]]·h)), and each measurement is predicted at its
// own time by an exact partial step from the grid point before it (only the measured row of it);
// both from one Taylor series of [[Ac, Bc], [0, 0]] per candidate (math::ExpmSeries: Horner sums,
// to double precision while ‖[[Ac, Bc], [0, 0]]‖₁·h ≤ 1, else the full exponential). The
// prediction is affine in the
// initial state x0, ŷ = G(θ)·x0 + f(θ), so x0 is solved by weighted linear least squares for every
// θ (variable projection, Golub & Pereyra), leaving a cost in θ alone:
//     J(θ) = min_x0 Σ_fixes ((y − ŷ)/σ_fix)² + Σ_gyro ((r − r̂)/σ_gyro)².
// J is minimised over log θ by Levenberg–Marquardt with box bounds (steps projected onto
// [θ_init/bound_factor, θ_init·bound_factor]), the Jacobian by forward differences (relative step
// 1e-6: one simulation per parameter).
//
// Standard errors come from the Gauss–Newton Hessian at the optimum scaled by the residual
// variance s² = J/(N − p − 4): Cov(log θ) = s²(JᵀJ)⁻¹, so stderr(θ_i)/θ_i = √Cov_ii.
// The fit is refused, with the reason, when it did not converge, when a parameter is not
// identifiable (relative standard error > max_relative_stderr) or when the model does not fit
// (RMS residual of y or r above max_residual_sigmas × the configured σ).
//
// Pure computation (no OS, no files); it allocates (the stacked residuals are dynamic), so it runs
// on a helper thread or offline, never in the control loop. Fixed-size Eigen for the 4-state model.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "adpilot/ident/raw_window.hpp"
#include "adpilot/model/lateral.hpp"

namespace adpilot::ident {

enum class FitParameter {
  kCornering,       // "c":  C_αf = C_αr = c (per tyre, eq. (2))
  kCorneringFront,  // "cf": C_αf
  kCorneringRear,   // "cr": C_αr
  kYawInertia,      // "iz": I_z
  kServoLag,  // "tau": the steering servo's time constant τ (τ·δ̇ = u − δ); with it the
              // model is model::ServoLateralModel, 5 states, δ at the window start solved
              // with x0
};

const char* to_string(FitParameter p);

// Parses a comma-separated list of "c", "cf", "cr", "iz", "tau" (e.g. "c", "c,tau" or "cf,cr,iz").
// Returns an empty string on success, else what is wrong (unknown name, repeated, "c" with
// "cf"/"cr").
std::string parse_fit_parameters(const std::string& text, std::vector<FitParameter>* out);

struct OutputErrorOptions {
  std::vector<FitParameter> fit{FitParameter::kCornering};
  double sigma_fix_m = 0.02;       // 1σ of a position fix (weight 1/σ)
  double sigma_gyro_radps = 0.01;  // 1σ of a gyro sample
  // The steering servo's time constant τ: 0 = no servo in the model (4 states); > 0 = the model
  // has it (5 states), fixed at this value (a bench measurement) or, with "tau" in `fit`, where
  // its fit starts. [0, 1]; "tau" needs it > 0. Why fixing it matters: the servo's lag and the
  // tyres' (m·V/(2(C_f + C_r))) are two first-order lags the data cannot tell apart — on a car
  // without a servo lag the fit of c and τ swaps them (c → its bound, τ → the tyres' 43 ms).
  double servo_time_constant_s = 0.0;
  // Simulation substeps per t_s; [1, 1000]. The steps are exact whatever their length: this only
  // keeps each step and partial step (≤ t_s/16 = 5 ms) where the series is used — ‖M‖₁·h ≤ 1 for
  // the default car down to ≈ 0.04 m/s (‖M‖₁ ≈ 24 /s at 0.29 m/s, growing as 1/V); 8 measured
  // the same time.
  int substeps = 16;
  int max_iterations = 50;            // Levenberg–Marquardt iterations; [1, 10000]
  double bound_factor = 20.0;         // θ ∈ [θ_init/f, θ_init·f]; (1, 1e6]
  double step_tolerance = 1e-8;       // converged when no |Δ log θ_i| exceeds this
  double max_relative_stderr = 0.10;  // identifiability limit on stderr/θ
  double max_residual_sigmas = 2.0;  // the model fits when RMS(y) ≤ this·σ_fix and the same for r
};

// Empty when valid, else the first bad field and its allowed range.
std::string validate(const OutputErrorOptions& o);

// The window prepared for simulation: u rows with strictly increasing times (of several rows at
// one time the last wins), the end of the last hold (last u row + t_s), the measurements inside
// [u.front().t, t_end] in time order, and the mean speed there.
struct Measurement {
  enum class Kind { kFix, kGyro } kind = Kind::kFix;
  double t = 0.0;
  double value = 0.0;
};

struct WindowData {
  std::vector<TimedValue> u;
  double t_end = 0.0;
  std::vector<Measurement> measurements;
  int fixes = 0;
  int gyro = 0;
  double speed_mps = 0.0;         // mean of v inside the window (all v when none falls inside)
  double speed_spread_mps = 0.0;  // max |v − mean| over the v used
};

// Empty string on success, else why the window cannot be used (fewer than 2 u rows, no v, no
// fixes inside the window, t_s not positive).
std::string prepare_window(const RawWindow& w, double sample_time_s, WindowData* out);

// Exact ZOH transition of ẋ = Ac·x + Bc·u over dt: exp([[Ac, Bc], [0, 0]]·dt) = [[Φ, Γ], [0, 1]].
struct Transition {
  Eigen::Matrix4d phi;
  Eigen::Vector4d gamma;
};
Transition zoh_transition(const Eigen::Matrix4d& ac, const Eigen::Vector4d& bc, double dt);

enum class IdentStatus {
  kAccepted,
  kBadWindow,        // the window or the options cannot be used
  kNotConverged,     // iteration limit, or the optimum lies on a bound
  kNotIdentifiable,  // stderr/θ above the limit, or a singular Hessian
  kModelDoesNotFit,  // RMS residuals above max_residual_sigmas·σ
};

const char* to_string(IdentStatus s);  // "accepted", "bad_window", "not_converged", ...

struct ParameterEstimate {
  FitParameter which = FitParameter::kCornering;
  double initial = 0.0;
  double value = 0.0;
  double std_error = 0.0;  // s·√((JᵀJ)⁻¹_ii) scaled to θ (delta method on log θ)
};

struct OutputErrorResult {
  IdentStatus status = IdentStatus::kBadWindow;
  std::string message;          // why, when status != kAccepted
  model::LateralParams params;  // the nominal parameters with the fitted values; speed_mps
                                // is the window's mean speed
  std::vector<ParameterEstimate> parameters;     // in the order of options.fit
  Eigen::Vector4d x0 = Eigen::Vector4d::Zero();  // state at the first u row's time
  // With "tau": the fitted servo time constant (also in `parameters`) and the road wheel's angle
  // at the first u row's time; 0 and 0 without a servo in the model.
  double servo_time_constant_s = 0.0;
  double delta0_rad = 0.0;
  bool has_servo() const { return servo_time_constant_s > 0.0; }
  double rms_y_m = 0.0;            // RMS of y − ŷ over the fixes used
  double rms_r_radps = 0.0;        // RMS of r − r̂ over the gyro samples used
  double residual_variance = 0.0;  // s² of the weighted residuals (≈ 1 when the σ are right)
  // Cov(log θ) = s²(JᵀJ)⁻¹ in the order of options.fit (empty when the Hessian is singular).
  Eigen::MatrixXd log_covariance;
  int fixes_used = 0;
  int gyro_used = 0;
  int iterations = 0;
  bool converged = false;
  bool ok() const { return status == IdentStatus::kAccepted; }
};

// `base` with the parameters `fit` set to `values` (same order; "tau" goes to *tau_s).
void set_parameters(const std::vector<FitParameter>& fit, const std::vector<double>& values,
                    model::LateralParams* base, double* tau_s);

// Fits options.fit starting from `nominal` (mass, I_z, C, l_f, l_r from the configuration;
// sample_time_s = the control period t_s, which is also how long the last u row holds).
OutputErrorResult fit_output_error(const RawWindow& w, const model::LateralParams& nominal,
                                   const OutputErrorOptions& options);

// The same on a prepared window.
OutputErrorResult fit_output_error(const WindowData& d, const model::LateralParams& nominal,
                                   const OutputErrorOptions& options);

}  // namespace adpilot::ident
