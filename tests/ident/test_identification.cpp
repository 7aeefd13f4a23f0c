// Output-error identification and the gain from a raw window, against independent truth: windows
// simulated from the true ZOH model (window_sim.hpp) with the sensors' noise, and K* from
// Algorithm 1 on the true model.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <vector>

#include "adpilot/ident/output_error.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/math/lqr.hpp"
#include "ident/window_sim.hpp"

using adpilot::ident::FitParameter;
using adpilot::ident::IdentStatus;
using adpilot::ident::OutputErrorOptions;
using adpilot::ident::WindowLearningConfig;
using adpilot::ident::WindowLearningStatus;
using adpilot::test::WindowSim;

namespace {

OutputErrorOptions options_for(const WindowSim& s) {
  OutputErrorOptions o;
  o.sigma_fix_m = s.sigma_fix_m;
  o.sigma_gyro_radps = s.sigma_gyro_radps;
  return o;
}

WindowLearningConfig learning_config(const WindowSim& s, double configured_c) {
  WindowLearningConfig c;
  c.nominal = s.car;
  c.nominal.cornering_front_n_per_rad = configured_c;
  c.nominal.cornering_rear_n_per_rad = configured_c;
  c.nominal.speed_mps = 0.3;  // replaced by the window's mean v
  c.ident = options_for(s);
  c.k0 = s.k0;
  return c;
}

double relative_error(const Eigen::RowVector4d& k, const Eigen::RowVector4d& truth) {
  return (k - truth).norm() / truth.norm();
}

}  // namespace

TEST_CASE("The output-error fit recovers the cornering stiffness within its standard error") {
  WindowSim s;
  s.seed = 3;
  const auto w = adpilot::test::simulate_window(s);
  // The configured stiffness is 2× off (10 N/rad, the study's start); the truth is 5.
  adpilot::model::LateralParams nominal = s.car;
  nominal.cornering_front_n_per_rad = nominal.cornering_rear_n_per_rad = 10.0;
  const auto r = adpilot::ident::fit_output_error(w, nominal, options_for(s));
  INFO(r.message);
  REQUIRE(r.ok());
  REQUIRE(r.parameters.size() == 1);
  const auto& c = r.parameters[0];
  INFO("C = " << c.value << " ± " << c.std_error << ", iterations " << r.iterations);
  CHECK(c.which == FitParameter::kCornering);
  CHECK(c.initial == 10.0);
  CHECK(std::abs(c.value - 5.0) < 4.0 * c.std_error);
  // The precision this window supports: measured 1.6–2.9 % over 20 seeds; well inside the 10 %
  // identifiability limit.
  CHECK(c.std_error / c.value < 0.03);
  CHECK(r.params.cornering_front_n_per_rad == c.value);
  CHECK(r.params.cornering_rear_n_per_rad == c.value);
  CHECK(r.params.speed_mps == Approx(0.2903));
  CHECK(r.converged);
  // With the right σ the residuals are the sensor noise: RMS ≈ σ (±25 %: ≥ 4 standard deviations
  // of an RMS over 133 fixes, 1/√(2·133) ≈ 6 %) and s² ≈ 1 over ~960 residuals.
  CHECK(r.rms_y_m == Approx(s.sigma_fix_m).epsilon(0.25));
  CHECK(r.rms_r_radps == Approx(s.sigma_gyro_radps).epsilon(0.25));
  CHECK(r.residual_variance == Approx(1.0).epsilon(0.2));
  CHECK(r.fixes_used == 133);
  CHECK(r.gyro_used == 831);
}

TEST_CASE(
    "C_f, C_r and I_z separately: each reported with its standard error, 100 samples do "
    "not determine all three") {
  // Measured: from one 100-sample window the data fix C/I_z and the steady-state response but
  // hardly the common scale of C_f, C_r and I_z (relative standard errors of order 100 %), so
  // the fit must refuse as not identifiable instead of returning numbers; and the truth lies
  // inside the reported uncertainty.
  WindowSim s;
  s.seed = 5;
  const auto w = adpilot::test::simulate_window(s);
  OutputErrorOptions o = options_for(s);
  REQUIRE(adpilot::ident::parse_fit_parameters("cf,cr,iz", &o.fit).empty());
  o.max_iterations = 200;
  const auto r = adpilot::ident::fit_output_error(w, s.car, o);
  INFO(r.message);
  CHECK(r.status == IdentStatus::kNotIdentifiable);
  REQUIRE(r.parameters.size() == 3);
  const double truth[] = {5.0, 5.0, 0.077};
  for (int i = 0; i < 3; ++i) {
    const auto& p = r.parameters[static_cast<std::size_t>(i)];
    INFO(adpilot::ident::to_string(p.which) << " = " << p.value << " ± " << p.std_error);
    CHECK(p.initial == truth[i]);
    CHECK(std::abs(p.value - truth[i]) < 4.0 * p.std_error);
  }
  CHECK(r.message.find("cf = ") != std::string::npos);
}

TEST_CASE("Fit parameter lists are parsed and checked") {
  std::vector<FitParameter> fit;
  CHECK(adpilot::ident::parse_fit_parameters("c,iz", &fit).empty());
  CHECK(fit == std::vector<FitParameter>{FitParameter::kCornering, FitParameter::kYawInertia});
  CHECK(adpilot::ident::parse_fit_parameters("c,cf", &fit).find("cannot be combined") !=
        std::string::npos);
  CHECK(adpilot::ident::parse_fit_parameters("cf,cf", &fit).find("twice") != std::string::npos);
  CHECK(adpilot::ident::parse_fit_parameters("mass", &fit).find("unknown parameter 'mass'") !=
        std::string::npos);
  OutputErrorOptions o;
  o.sigma_fix_m = 0.0;
  CHECK(adpilot::ident::validate(o).find("sigma_fix_m") != std::string::npos);
}

TEST_CASE("A window of pure noise is refused as not identifiable") {
  WindowSim s;
  s.seed = 11;
  s.zero_input = true;  // u ≡ 0, the car on the centre line: y and r are sensor noise only
  const auto w = adpilot::test::simulate_window(s);
  const auto r = adpilot::ident::fit_output_error(w, s.car, options_for(s));
  INFO(r.message);
  CHECK(r.status == IdentStatus::kNotIdentifiable);
  CHECK(r.message.find("standard error") != std::string::npos);
  const auto l = adpilot::ident::learn_from_window(w, learning_config(s, 5.0));
  CHECK(l.status == WindowLearningStatus::kIdentificationRefused);
  CHECK(l.reason() == "not_identifiable");
}

TEST_CASE(
    "Data the model cannot describe (a 10x gyro scale) are refused: residuals above 2 sigma") {
  WindowSim s;
  s.seed = 13;
  s.gyro_scale = 10.0;
  const auto w = adpilot::test::simulate_window(s);
  const auto r = adpilot::ident::fit_output_error(w, s.car, options_for(s));
  INFO(r.message << " rms_y " << r.rms_y_m << " rms_r " << r.rms_r_radps);
  CHECK(r.status == IdentStatus::kModelDoesNotFit);
  CHECK(r.rms_r_radps > 2.0 * s.sigma_gyro_radps);
  const auto l = adpilot::ident::learn_from_window(w, learning_config(s, 5.0));
  CHECK(l.reason() == "model_does_not_fit");
}

TEST_CASE("The RTS smoother with the true model tracks the true states far below the fix noise") {
  WindowSim s;
  s.seed = 21;
  std::vector<Eigen::Vector4d> truth;
  const auto w = adpilot::test::simulate_window(s, &truth);
  REQUIRE(truth.size() == 101);
  adpilot::ident::WindowData d;
  REQUIRE(adpilot::ident::prepare_window(w, s.car.sample_time_s, &d).empty());
  const auto c = adpilot::model::continuous_lateral_model(s.car);
  const auto xs = adpilot::ident::rts_smooth(d, c.a, c.b, Eigen::Vector4d::Zero(), 1.0, 1e-8,
                                             s.sigma_fix_m, s.sigma_gyro_radps);
  REQUIRE(xs.size() == 101);
  // RMS over the 101 control ticks against what one sensor sample gives: a fix (σ_fix) for x1,
  // a gyro sample (σ_gyro) for x4. Through the model, 133 fixes and 831 gyro samples must do
  // several times better than one.
  double sx1 = 0.0, sx4 = 0.0;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    sx1 += std::pow(xs[k](0) - truth[k](0), 2);
    sx4 += std::pow(xs[k](3) - truth[k](3), 2);
  }
  const double rms_x1 = std::sqrt(sx1 / 101.0), rms_x4 = std::sqrt(sx4 / 101.0);
  INFO("RMS error x1 " << rms_x1 << " m, x4 " << rms_x4 << " rad/s");
  CHECK(rms_x1 < s.sigma_fix_m / 4);
  CHECK(rms_x4 < s.sigma_gyro_radps / 4);
}

TEST_CASE("The gain from a window is within 1 % of K*, Algorithms 1 and 2 agree, rho <= 0.995") {
  WindowSim s;
  s.seed = 4;
  const auto w = adpilot::test::simulate_window(s);
  const auto res = adpilot::ident::learn_from_window(w, learning_config(s, 10.0));
  INFO(res.reason() << ": " << res.message);
  REQUIRE(res.ok());
  const Eigen::RowVector4d k_star = adpilot::test::true_optimal_gain(s);
  INFO("K " << res.k << "  K* " << k_star << "  K_model " << res.k_model);
  CHECK(relative_error(res.k, k_star) < 0.01);
  CHECK(relative_error(res.k_model, k_star) < 0.01);
  CHECK(res.relative_disagreement < 1e-3);
  CHECK(relative_error(res.k, res.k_model) == Approx(res.relative_disagreement));
  CHECK(res.samples == 100);
  CHECK(res.skipped_transitions == 0);
  CHECK(res.rho_closed_loop <= 0.995);
  CHECK(res.rho_closed_loop ==
        Approx(adpilot::math::spectral_radius(res.identified.a - res.identified.b * res.k)));
  // And it stabilises the true plant.
  const auto plant = adpilot::model::zoh_lateral_model(s.car);
  CHECK(adpilot::math::spectral_radius(plant.a - plant.b * res.k) < 0.995);
}

TEST_CASE("Window learning refuses a gain when the closed-loop margin is not met") {
  // The same accepted window with the margin set below the achieved ρ must be refused.
  WindowSim s;
  s.seed = 4;
  const auto w = adpilot::test::simulate_window(s);
  auto c = learning_config(s, 5.0);
  const auto ok = adpilot::ident::learn_from_window(w, c);
  REQUIRE(ok.ok());
  c.max_closed_loop_rho = ok.rho_closed_loop * 0.999;
  const auto refused = adpilot::ident::learn_from_window(w, c);
  CHECK(refused.reason() == "closed_loop_margin");
  c.max_closed_loop_rho = 0.995;
  c.agreement_tolerance = ok.relative_disagreement * 0.5;
  CHECK(adpilot::ident::learn_from_window(w, c).reason() == "algorithms_disagree");
}

namespace {

struct StudyRow {
  double error = 0.0;
  bool accepted = false;
  double seconds = 0.0;
};

std::vector<StudyRow> study(int seeds) {
  std::vector<StudyRow> rows;
  for (int seed = 1; seed <= seeds; ++seed) {
    WindowSim s;
    s.seed = static_cast<std::uint64_t>(seed);
    const auto w = adpilot::test::simulate_window(s);
    const auto start = std::chrono::steady_clock::now();
    const auto res = adpilot::ident::learn_from_window(w, learning_config(s, 10.0));
    StudyRow row;
    row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    row.accepted = res.ok();
    row.error = relative_error(res.k, adpilot::test::true_optimal_gain(s));
    if (!res.ok()) {
      WARN("seed " << seed << " refused: " << res.reason() << ": " << res.message);
    }
    rows.push_back(row);
  }
  return rows;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void report(const std::vector<StudyRow>& rows, double* med, double* max_err, int* accepted) {
  std::vector<double> errors, times;
  *accepted = 0;
  for (const auto& r : rows) {
    *accepted += r.accepted ? 1 : 0;
    if (r.accepted) {
      errors.push_back(r.error);
    }
    times.push_back(r.seconds);
  }
  *med = errors.empty() ? 1.0 : median(errors);
  *max_err = errors.empty() ? 1.0 : *std::max_element(errors.begin(), errors.end());
  WARN("study: " << *accepted << "/" << rows.size() << " accepted, median |K-K*|/|K*| "
                 << 100.0 * *med << " %, max " << 100.0 * *max_err << " %, median time "
                 << median(times) << " s per window");
}

}  // namespace

TEST_CASE("Study (5 seeds): 100 samples, report K0, 0.2 rad: all accepted, max error <= 5 %") {
  double med = 0.0, max_err = 0.0;
  int accepted = 0;
  report(study(5), &med, &max_err, &accepted);
  CHECK(accepted == 5);
  CHECK(max_err <= 0.05);
}

// The 20-seed version for measurements (hidden: `test_ident "[.study20]"`).
TEST_CASE("Study (20 seeds)", "[.study20]") {
  double med = 0.0, max_err = 0.0;
  int accepted = 0;
  report(study(20), &med, &max_err, &accepted);
  CHECK(accepted >= 19);
  CHECK(max_err <= 0.05);
}
