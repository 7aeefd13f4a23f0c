// adpilot learn --raw FILE.csv --config CONFIG: the lane-change gain from one raw learning window
//: output-error identification of eqs. (1)–(2), Algorithm 2 on RTS-smoothed states of
// the identified model, cross-checked by Algorithm 1, ρ(A_id − B_id K) ≤ 0.995. The computation
// is ident::learn_from_window with runtime::window_learning_config(), as in the daemon.
#include <algorithm>
#include <chrono>
#include <iostream>
#include <optional>

#include "adpilot/args.hpp"
#include "adpilot/format.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/json.hpp"
#include "adpilot/learn_raw.hpp"
#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/raw_window_file.hpp"
#include "adpilot/runtime/window_learning_config.hpp"

namespace adpilot::cli {

bool is_learn_raw(const std::vector<std::string>& args) {
  for (const std::string& a : args) {
    if (a == "--raw" || a.rfind("--raw=", 0) == 0) {
      return true;
    }
  }
  return false;
}

const char* learn_raw_help() {
  return "--raw FILE.csv --config CONFIG: the gain from one raw learning window.\n"
         "FILE.csv: '# key: value' comment lines (vehicle, speed_bin, k0, sigma_fix_m,\n"
         "sigma_gyro_radps, software_version), then the header t,u,y,r,v; u the applied\n"
         "steering (rad, held until the next u row), y a fix's lateral offset x1 (m), r a\n"
         "gyro yaw rate x4 (rad/s), v the speed (m/s); empty cells are absent values.\n"
         "Steps: (1) output-error fit of the cornering stiffness (front = rear; --fit\n"
         "cf,cr,iz for more) from the applied u, weighted by 1/sigma_fix and 1/sigma_gyro\n"
         "(the window's sigma metadata, else the config's estimator.position_std_m and\n"
         "yaw_rate_std_radps; --sigma-fix/--sigma-gyro override); refused when not\n"
         "converged, not identifiable (stderr > 10 %) or residual RMS > 2 sigma.\n"
         "(2) Algorithm 2 (model-free policy iteration) on the window's states from an RTS\n"
         "smoother with the identified model; (3) Algorithm 1 on the identified model as\n"
         "the cross-check: refused unless they agree to 1e-3; (4) refused when\n"
         "rho(A_id - B_id K) > 0.995. Car, t_s, K0, Q, R and the learner's options come\n"
         "from CONFIG (--q/--r override Q and R). With the steering servo's lag in the\n"
         "model (control.servo_time_constant_s > 0 or --servo-tau S; --fit c,tau fits it)\n"
         "(2)-(4) run on the 5-state model z = (x, delta), and K is the best 4-entry gain\n"
         "on it; refused when K moves by more than 5 % over the parameters' 1-sigma\n"
         "ellipsoid. Exit status 0 when accepted, 1 refused.\n"
         "Options with --raw: --config CONFIG (required), --q LIST (4 values), --r R,\n"
         "--fit LIST (c | cf,cr,iz | c,tau | ...), --servo-tau S, --sigma-fix M,\n"
         "--sigma-gyro RADPS,\n"
         "--substeps N (default 16), --repeat N (time N runs: the median), --json.\n"
         "--json keys: K, K_model, P (null when not computed), parameters {name: {value,\n"
         "stderr, initial}}, residual_rms {y, r}, sigma {fix, gyro}, rho_closed_loop,\n"
         "iterations {fit, algorithm2, algorithm1}, relative_disagreement, speed_mps,\n"
         "samples, servo (null, or {tau, gain_spread, K_z, K_z_model}), servo_dropped,\n"
         "status ('accepted' or the refusal reason: bad_window, not_converged,\n"
         "not_identifiable, model_does_not_fit, model_based_failed, learner_refused,\n"
         "algorithms_disagree, closed_loop_margin, bad_config), message, fit_time_s (the\n"
         "whole computation; the median of --repeat runs).";
}

namespace {

template <int D>
Eigen::Matrix<double, D, 1> diagonal_values(const std::vector<double>& v, const char* option,
                                            const Eigen::Matrix<double, D, 1>& fallback) {
  if (v.empty()) {
    return fallback;
  }
  if (static_cast<int>(v.size()) != D) {
    throw UsageError(std::string(option) + " needs " + std::to_string(D) + " values, got " +
                     std::to_string(v.size()));
  }
  Eigen::Matrix<double, D, 1> out;
  for (int i = 0; i < D; ++i) {
    out(i) = v[static_cast<std::size_t>(i)];
  }
  return out;
}

// The command line of the raw-window path; the help is learn_raw_help().
ArgParser learn_raw_parser() {
  ArgParser p("adpilot learn", "--raw FILE.csv --config CONFIG [options]", learn_raw_help());
  p.add_option("--raw", "FILE", "the raw learning window (CSV t,u,y,r,v; required)");
  p.add_option("--config", "CONFIG", "daemon configuration (car, t_s, K0, Q, R; required)");
  p.add_option("--q", "LIST", "diagonal of Q, 4 values (default: control.q_diag)");
  p.add_option("--r", "R", "R, 1 value (default: control.r_diag)");
  p.add_option("--fit", "LIST", "parameters to fit: c (C_f = C_r, default) or from cf,cr,iz,tau");
  p.add_option("--servo-tau", "S",
               "the servo's time constant in the model, s (0 = none; default: "
               "control.servo_time_constant_s); with --fit ...,tau where its fit starts");
  p.add_option("--sigma-fix", "M", "1 sigma of a position fix (m), overrides the window/config");
  p.add_option("--sigma-gyro", "RADPS", "1 sigma of a gyro sample (rad/s), overrides");
  p.add_option("--substeps", "N", "simulation substeps per t_s (default 16)");
  p.add_flag("--json", "print one JSON object instead of the summary");
  p.add_option("--repeat", "N",
               "run the whole computation N times and report the median time (default 1; "
               "tools/run-bench)");
  return p;
}

// No positionals, and both --raw and --config given.
void check_required(const ArgParser& p) {
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] +
                     "' with --raw (see adpilot learn --help)");
  }
  if (!p.value("--raw")) {
    throw UsageError("--raw needs FILE.csv");
  }
  if (!p.value("--config")) {
    throw UsageError("--raw needs --config CONFIG (the car, t_s, K0, Q and R)");
  }
}

// Reads the configuration and the window at `path` and derives the learning configuration from
// them, as the daemon does; nullopt (the error printed) when a file or the pair is unusable.
std::optional<ident::WindowLearningConfig> load_inputs(const ArgParser& p, const std::string& path,
                                                       ident::RawWindow* window) {
  runtime::DaemonConfig config;
  try {
    config = runtime::load_daemon_config(*p.value("--config"));
    *window = runtime::read_raw_window_file(path);
  } catch (const runtime::ConfigError& e) {
    std::cerr << "adpilot learn: error: " << e.what() << "\n";
    return std::nullopt;
  } catch (const ident::RawWindowError& e) {
    std::cerr << "adpilot learn: error: " << e.what() << "\n";
    return std::nullopt;
  }
  try {
    return runtime::window_learning_config(config, window);
  } catch (const std::invalid_argument& e) {
    std::cerr << "adpilot learn: error: " << path << ": " << e.what() << "\n";
    return std::nullopt;
  }
}

// The command line's overrides of Q, R, the fitted parameters, the sigmas and the substeps;
// the result is validated.
void apply_overrides(const ArgParser& p, ident::WindowLearningConfig* c) {
  if (p.value("--q")) {
    const Eigen::Vector4d q =
        diagonal_values<4>(parse_double_list("--q", *p.value("--q")), "--q", c->q.diagonal());
    c->q = q.asDiagonal();
  }
  if (p.value("--r")) {
    c->r = diagonal_values<1>(parse_double_list("--r", *p.value("--r")), "--r",
                              Eigen::Matrix<double, 1, 1>::Constant(c->r))(0);
  }
  if (p.value("--fit")) {
    if (const std::string e = ident::parse_fit_parameters(*p.value("--fit"), &c->ident.fit);
        !e.empty()) {
      throw UsageError("--fit: " + e);
    }
  }
  if (p.value("--servo-tau")) {
    c->ident.servo_time_constant_s = parse_double("--servo-tau", *p.value("--servo-tau"));
  }
  if (p.value("--sigma-fix")) {
    c->ident.sigma_fix_m = parse_double("--sigma-fix", *p.value("--sigma-fix"));
  }
  if (p.value("--sigma-gyro")) {
    c->ident.sigma_gyro_radps = parse_double("--sigma-gyro", *p.value("--sigma-gyro"));
  }
  if (p.value("--substeps")) {
    c->ident.substeps = static_cast<int>(parse_long("--substeps", *p.value("--substeps")));
  }
  if (const std::string e = ident::validate(*c); !e.empty()) {
    throw UsageError(e);
  }
}

// --json: the result as one JSON object (the keys learn_raw_help() lists).
void print_json(const ident::WindowLearningResult& res, const ident::WindowLearningConfig& c,
                double seconds) {
  json::Object params;
  for (const auto& e : res.ident.parameters) {
    json::Object one;
    one.num("value", e.value).num("stderr", e.std_error).num("initial", e.initial);
    params.raw(ident::to_string(e.which), one.done());
  }
  json::Object rms, sigma, iterations;
  rms.num("y", res.ident.rms_y_m).num("r", res.ident.rms_r_radps);
  sigma.num("fix", c.ident.sigma_fix_m).num("gyro", c.ident.sigma_gyro_radps);
  iterations.num("fit", res.ident.iterations)
      .num("algorithm2", res.learner_iterations)
      .num("algorithm1", res.model_iterations);
  json::Object obj;
  obj.str("status", res.reason()).str("message", res.message);
  // Gains that were not computed (an earlier refusal) are null, never zeros.
  using S = ident::WindowLearningStatus;
  const bool have_model = res.status == S::kAccepted || res.status == S::kLearnerRefused ||
                          res.status == S::kDisagree || res.status == S::kClosedLoopMargin;
  const bool have_k = have_model && res.status != S::kLearnerRefused;
  obj.raw("K", have_k ? json::matrix(res.k) : "null");
  obj.raw("K_model", have_model ? json::matrix(res.k_model) : "null");
  obj.raw("P", have_k ? json::matrix(res.p) : "null");
  obj.raw("parameters", params.done()).raw("residual_rms", rms.done());
  obj.raw("sigma", sigma.done());
  obj.num("rho_closed_loop", res.rho_closed_loop);
  obj.num("relative_disagreement", res.relative_disagreement);
  obj.raw("iterations", iterations.done());
  obj.num("speed_mps", res.ident.params.speed_mps);
  obj.num("samples", res.samples).boolean("resampled", res.resampled);
  if (res.servo) {
    json::Object servo;
    servo.num("tau", res.ident.servo_time_constant_s).num("gain_spread", res.gain_spread);
    servo.raw("K_z", json::matrix(res.k_servo)).raw("K_z_model", json::matrix(res.k_servo_model));
    obj.raw("servo", servo.done());
  } else {
    obj.raw("servo", "null");
  }
  obj.str("servo_dropped", res.servo_dropped);
  obj.num("fixes", res.ident.fixes_used).num("gyro_samples", res.ident.gyro_used);
  obj.num("fit_time_s", seconds);
  std::cout << obj.done() << "\n";
}

// The result as a summary: the window, the fit, and the gains when they were computed.
void print_text(const ident::WindowLearningResult& res, const ident::WindowLearningConfig& c,
                const std::string& path, const ident::RawWindow& window) {
  std::cout << "window         " << path << ": " << res.ident.fixes_used << " fixes, "
            << res.ident.gyro_used << " gyro samples, " << window.u.size() << " u rows, "
            << res.ident.params.speed_mps << " m/s\n";
  for (const auto& e : res.ident.parameters) {
    std::cout << "parameter      " << ident::to_string(e.which) << " = " << e.value << " +- "
              << e.std_error << " (configured " << e.initial << ")\n";
  }
  std::cout << "residual RMS   y " << res.ident.rms_y_m << " m (sigma " << c.ident.sigma_fix_m
            << "), r " << res.ident.rms_r_radps << " rad/s (sigma " << c.ident.sigma_gyro_radps
            << ")\n";
  std::cout << "iterations     fit " << res.ident.iterations << ", Algorithm 2 "
            << res.learner_iterations << ", Algorithm 1 " << res.model_iterations << "\n";
  if (res.status == ident::WindowLearningStatus::kAccepted ||
      res.status == ident::WindowLearningStatus::kDisagree ||
      res.status == ident::WindowLearningStatus::kClosedLoopMargin) {
    std::cout << "K (Alg. 2)     " << row_text(res.k) << "  (" << res.samples
              << " smoothed transitions)\n";
    std::cout << "K (Alg. 1)     " << row_text(res.k_model) << "  (relative difference "
              << res.relative_disagreement << ")\n";
    std::cout << "rho(A-BK)      " << res.rho_closed_loop << "\n";
  }
  if (res.servo) {
    std::cout << "servo          tau = " << res.ident.servo_time_constant_s
              << " s in the model; K on z = (x, delta): Alg. 2 " << row_text(res.k_servo)
              << ", Alg. 1 " << row_text(res.k_servo_model) << "; gain spread "
              << 100.0 * res.gain_spread << " %\n";
  } else if (!res.servo_dropped.empty()) {
    std::cout << "servo          not in the model: " << res.servo_dropped << "\n";
  }
  std::cout << "status         " << res.reason() << "\n";
}

}  // namespace

// adpilot learn --raw: the gain from one raw window; status 0 when accepted, 1 when refused.
int run_learn_raw(const std::vector<std::string>& args) {
  ArgParser p = learn_raw_parser();
  if (!p.parse(args)) {
    return 0;
  }
  check_required(p);
  const std::string path = *p.value("--raw");
  ident::RawWindow window;
  std::optional<ident::WindowLearningConfig> c = load_inputs(p, path, &window);
  if (!c) {
    return 1;
  }
  apply_overrides(p, &*c);

  const long repeat = p.value("--repeat") ? parse_long("--repeat", *p.value("--repeat")) : 1;
  if (repeat < 1 || repeat > 100000) {
    throw UsageError("--repeat must be in [1, 100000]");
  }
  ident::WindowLearningResult res;
  std::vector<double> times;
  for (long i = 0; i < repeat; ++i) {
    const auto start = std::chrono::steady_clock::now();
    res = ident::learn_from_window(window, *c);
    times.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::nth_element(times.begin(), times.begin() + static_cast<long>(times.size() / 2), times.end());
  const double seconds = times[times.size() / 2];

  if (p.has("--json")) {
    print_json(res, *c, seconds);
  } else {
    print_text(res, *c, path, window);
  }
  if (!res.ok()) {
    std::cerr << "adpilot learn: refused: " << res.reason() << ": " << res.message << "\n";
    return 1;
  }
  return 0;
}

}  // namespace adpilot::cli
