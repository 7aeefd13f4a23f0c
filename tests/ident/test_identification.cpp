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
#include "adpilot/math/partial_state_gain.hpp"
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
  CHECK_FALSE(res.resampled);  // recorded on the grid: the u rows' own times
  CHECK(res.rho_closed_loop <= 0.995);
  CHECK(res.rho_closed_loop ==
        Approx(adpilot::math::spectral_radius(res.identified.a - res.identified.b * res.k)));
  // And it stabilises the true plant.
  const auto plant = adpilot::model::zoh_lateral_model(s.car);
  CHECK(adpilot::math::spectral_radius(plant.a - plant.b * res.k) < 0.995);
}

TEST_CASE("A fix-synchronous window (ticks 62.5 or 125 ms apart) is resampled and learns K*") {
  WindowSim s;
  s.seed = 4;
  s.fix_synchronous = true;
  s.samples = 300;  // one transition of t_s per 125 ms hold: about a third of the ticks
  const auto w = adpilot::test::simulate_window(s);
  // The intervals really are the fix period's multiples, not t_s.
  std::size_t short_holds = 0, long_holds = 0;
  for (std::size_t i = 0; i + 1 < w.u.size(); ++i) {
    const double h = w.u[i + 1].t - w.u[i].t;
    short_holds += std::abs(h - 0.0625) < 1e-9 ? 1 : 0;
    long_holds += std::abs(h - 0.125) < 1e-9 ? 1 : 0;
  }
  REQUIRE(short_holds + long_holds == w.u.size() - 1);
  REQUIRE(long_holds > 90);
  const auto res = adpilot::ident::learn_from_window(w, learning_config(s, 10.0));
  INFO(res.reason() << ": " << res.message);
  REQUIRE(res.ok());
  CHECK(res.resampled);
  // One sample per hold of at least t_s, each exactly t_s long.
  CHECK(res.samples == static_cast<int>(long_holds) + 1);  // the last u row holds t_s too
  const Eigen::RowVector4d k_star = adpilot::test::true_optimal_gain(s);
  INFO("K " << res.k << "  K* " << k_star << "  c " << res.ident.params.cornering_front_n_per_rad);
  CHECK(relative_error(res.k, k_star) < 0.01);
  CHECK(res.relative_disagreement < 1e-3);
  // The grid window of the same car and seed, for comparison: both within 1 % of K*.
  s.fix_synchronous = false;
  const auto grid = adpilot::ident::learn_from_window(adpilot::test::simulate_window(s),
                                                      learning_config(s, 10.0));
  REQUIRE(grid.ok());
  CHECK_FALSE(grid.resampled);
  CHECK(relative_error(grid.k, k_star) < 0.01);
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

TEST_CASE(
    "With a servo lag the fit recovers C and tau and the gain is the true car's best 4-entry "
    "gain") {
  // A window from a car whose road wheel lags the command (τ = 0.05 s), with sensors 20× finer
  // than the car's (1 mm fixes, 1e-4 rad/s gyro): C and τ within 4 standard errors and 1 %, and
  // the learned gain to 1e-3 against the best 4-entry gain of the true 5-state model
  // (math::best_partial_state_gain on model::zoh_servo_lateral_model of the true car).
  WindowSim s;
  s.seed = 2;
  s.servo_tau_s = 0.05;
  s.sigma_fix_m = 1e-3;
  s.sigma_gyro_radps = 1e-4;
  s.quantum_m = 1e-9;
  const auto w = adpilot::test::simulate_window(s);
  WindowLearningConfig c = learning_config(s, 7.0);  // C configured 40 % high
  REQUIRE(adpilot::ident::parse_fit_parameters("c,tau", &c.ident.fit).empty());
  c.ident.servo_time_constant_s = 0.08;  // τ 60 % high
  const auto res = adpilot::ident::learn_from_window(w, c);
  INFO(res.reason() << ": " << res.message);
  REQUIRE(res.ok());
  REQUIRE(res.servo);
  REQUIRE(res.ident.parameters.size() == 2);
  const auto& c_fit = res.ident.parameters[0];
  const auto& tau_fit = res.ident.parameters[1];
  INFO("C = " << c_fit.value << " ± " << c_fit.std_error << ", tau = " << tau_fit.value << " ± "
              << tau_fit.std_error);
  CHECK(std::abs(c_fit.value - 5.0) < 4.0 * c_fit.std_error);
  CHECK(std::abs(tau_fit.value - 0.05) < 4.0 * tau_fit.std_error);
  CHECK(std::abs(c_fit.value - 5.0) < 0.01 * 5.0);
  CHECK(std::abs(tau_fit.value - 0.05) < 0.01 * 0.05);
  CHECK(res.ident.servo_time_constant_s == res.ident.parameters[1].value);
  // Algorithm 2 on the smoothed (x, δ) agrees with Algorithm 1 on the identified model.
  CHECK(res.relative_disagreement < 1e-3);
  adpilot::model::LateralParams truth = s.car;
  truth.speed_mps = 0.2903;
  const auto plant = adpilot::model::zoh_servo_lateral_model(truth, 0.05);
  const auto best = adpilot::math::best_partial_state_gain(
      plant.a, plant.b, Eigen::MatrixXd::Identity(4, 4), 1.0, Eigen::RowVectorXd(s.k0));
  const Eigen::RowVector4d k_best = best.k;
  INFO("K " << res.k << "  K_best " << k_best);
  CHECK(relative_error(res.k, k_best) < 1e-3);
  // It is not K* of the lag-free model (the servo matters: several per cent here).
  CHECK(relative_error(k_best, adpilot::test::true_optimal_gain(s)) > 0.03);
  CHECK(res.gain_spread < c.max_gain_spread);
  CHECK(res.rho_closed_loop <= 0.995);
  Eigen::Matrix<double, 1, 5> kz = Eigen::Matrix<double, 1, 5>::Zero();
  kz.head<4>() = res.k;
  CHECK(adpilot::math::spectral_radius(plant.a - plant.b * kz) < 0.995);
}

TEST_CASE("With a servo lag a window that does not determine the gain is refused with the spread") {
  // Realistic sensors (2 cm fixes, 0.01 rad/s gyro), 100 samples: C and τ lie on a ridge (c/τ is
  // what the data fix). Whatever the seed gives, the verdict must match the spread: accepted
  // only when the gain moves by at most max_gain_spread over the 1σ ellipsoid.
  int accepted = 0, refused = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    WindowSim s;
    s.seed = seed;
    s.servo_tau_s = 0.05;
    const auto w = adpilot::test::simulate_window(s);
    WindowLearningConfig c = learning_config(s, 5.0);
    REQUIRE(adpilot::ident::parse_fit_parameters("c,tau", &c.ident.fit).empty());
    c.ident.servo_time_constant_s = 0.05;
    const auto res = adpilot::ident::learn_from_window(w, c);
    INFO("seed " << seed << ": " << res.reason() << ": " << res.message);
    if (res.ok()) {
      ++accepted;
      CHECK(res.gain_spread <= c.max_gain_spread);
    } else if (res.ident.status == IdentStatus::kNotIdentifiable) {
      ++refused;
      CHECK(res.gain_spread > c.max_gain_spread);
      CHECK(res.message.find("the gain is not determined") != std::string::npos);
    }
  }
  CHECK(accepted + refused == 4);
  // "tau" needs where its fit starts.
  WindowLearningConfig bad = learning_config(WindowSim{}, 5.0);
  REQUIRE(adpilot::ident::parse_fit_parameters("c,tau", &bad.ident.fit).empty());
  CHECK(adpilot::ident::validate(bad).find("'tau' needs servo_time_constant_s > 0") !=
        std::string::npos);
}

TEST_CASE("With the servo's time constant known the fit of C alone gives the best 4-entry gain") {
  // τ from a bench measurement (control.servo_time_constant_s), C fitted: the ridge between the
  // two lags is gone, so the car's sensors (2 cm fixes, 0.01 rad/s gyro) give the true car's best
  // 4-entry gain to about the lag-free case's precision.
  WindowSim s;
  s.seed = 1;
  s.servo_tau_s = 0.05;
  const auto w = adpilot::test::simulate_window(s);
  WindowLearningConfig c = learning_config(s, 10.0);
  c.ident.servo_time_constant_s = 0.05;
  const auto res = adpilot::ident::learn_from_window(w, c);
  INFO(res.reason() << ": " << res.message);
  REQUIRE(res.ok());
  CHECK(res.servo);
  REQUIRE(res.ident.parameters.size() == 1);
  CHECK(std::abs(res.ident.parameters[0].value - 5.0) < 4.0 * res.ident.parameters[0].std_error);
  adpilot::model::LateralParams truth = s.car;
  const auto plant = adpilot::model::zoh_servo_lateral_model(truth, 0.05);
  const auto best = adpilot::math::best_partial_state_gain(
      plant.a, plant.b, Eigen::MatrixXd::Identity(4, 4), 1.0, Eigen::RowVectorXd(s.k0));
  INFO("K " << res.k << "  K_best " << best.k);
  CHECK(relative_error(res.k, Eigen::RowVector4d(best.k)) < 0.02);
  // Without the servo in the model the same window gives a gain far from it.
  c.ident.servo_time_constant_s = 0.0;
  const auto plain = adpilot::ident::learn_from_window(w, c);
  if (plain.ok()) {
    CHECK(relative_error(plain.k, Eigen::RowVector4d(best.k)) > 0.05);
  }
}

TEST_CASE("Sensors 2000x finer than the car's still learn: the smoother's noise is relative") {
  // Defect found with the servo work: with an absolute process noise (1e-12 units²/s) the
  // smoother followed 10 µm fixes instead of the identified model, and Algorithm 2 on its states
  // was refused (algorithms disagree below σ_fix = 3e-5 m, "P not positive definite" with the
  // servo below 1e-4 m): better sensors made the car refuse to learn.
  for (const double tau : {0.0, 0.05}) {
    for (const double sigma : {1e-3, 1e-5}) {
      WindowSim s;
      s.seed = 2;
      s.servo_tau_s = tau;
      s.sigma_fix_m = sigma;
      s.sigma_gyro_radps = sigma / 10;
      s.quantum_m = 1e-9;
      const auto w = adpilot::test::simulate_window(s);
      WindowLearningConfig c = learning_config(s, 7.0);
      c.ident.servo_time_constant_s = tau;
      const auto res = adpilot::ident::learn_from_window(w, c);
      INFO("tau " << tau << ", sigma_fix " << sigma << ": " << res.reason() << ": " << res.message);
      CHECK(res.ok());
      CHECK(res.relative_disagreement < 1e-3);
    }
  }
}
