// adpilot sim lane-change: the report's full-state lane-change experiment on the simulated car,
// and with --output-feedback the output-feedback one (Algorithm 4, §2.3.4).
#include <fstream>
#include <iomanip>
#include <iostream>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/experiments/lane_change_config.hpp"
#include "adpilot/format.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/config_error.hpp"

namespace adpilot::cli {
namespace {

void write_trajectory(std::ostream& out, const char* phase, const experiments::Trajectory& t) {
  for (std::size_t k = 0; k < t.x.size(); ++k) {
    out << phase << "," << k;
    for (int i = 0; i < 4; ++i) {
      out << "," << t.x[k](i);
    }
    out << ",";
    if (k < t.u.size()) {
      out << t.u[k];
    }
    out << "\n";
  }
}

void open_or_throw(std::ofstream& f, const std::string& path) {
  f.open(path);
  if (!f) {
    throw std::runtime_error(path + ": cannot open for writing");
  }
  f << std::setprecision(17);
}

void write_output_trajectory(std::ostream& out, const char* phase,
                             const experiments::OutputTrajectory& t) {
  for (std::size_t k = 0; k < t.x.size(); ++k) {
    out << phase << "," << k;
    for (int i = 0; i < 4; ++i) {
      out << "," << t.x[k](i);
    }
    out << ",";
    if (k < t.u.size()) {
      out << t.u[k] << "," << t.y[k](0) << "," << t.y[k](1);
    } else {
      out << ",,";
    }
    out << "\n";
  }
}

// The output-feedback experiment's configuration: `config` with --n-obs, --k0, --q and --eps,
// validated.
experiments::OutputFeedbackLaneChangeConfig output_feedback_config(
    const ArgParser& p, const experiments::LaneChangeConfig& config) {
  experiments::OutputFeedbackLaneChangeConfig c;
  c.base = config;
  if (const auto v = p.value("--n-obs")) {
    if (parse_long("--n-obs", *v) != 2) {
      throw UsageError(
          "--n-obs: only N = 2 is supported (y = lateral offset and heading: r*N = n "
          "= 4)");
    }
  }
  if (const auto v = p.value("--k0")) {
    const auto k = parse_double_list("--k0", *v);
    if (k.size() != 6) {
      throw UsageError(
          "--k0 needs 6 values (K0 on z = u(k-1),u(k-2),y1(k-1),y2(k-1),y1(k-2),"
          "y2(k-2)), got " +
          std::to_string(k.size()));
    }
    c.k0 = experiments::OutputGain(Eigen::Map<const experiments::OutputGain>(k.data()));
  }
  if (const auto v = p.value("--q")) {
    const auto q = parse_double_list("--q", *v);
    if (q.size() != 2) {
      throw UsageError("--q needs 2 values (the diagonal of Q on y), got " +
                       std::to_string(q.size()));
    }
    c.q_y_diag << q[0], q[1];
  }
  if (const auto v = p.value("--eps")) {
    c.learner.epsilon = parse_double("--eps", *v);
  }
  const std::string error = experiments::validate(c);
  if (!error.empty()) {
    throw UsageError(error);
  }
  return c;
}

// --csv and --training-csv of the output-feedback experiment.
void write_output_feedback_csvs(const ArgParser& p,
                                const experiments::OutputFeedbackLaneChangeResult& r) {
  if (const auto path = p.value("--csv")) {
    std::ofstream f;
    open_or_throw(f, *path);
    f << "phase,k,x1,x2,x3,x4,u1,y1,y2\n";
    write_output_trajectory(f, "training", r.training);
    write_output_trajectory(f, "test_k0", r.test_k0);
    write_output_trajectory(f, "test_learned", r.test_learned);
  }
  if (const auto path = p.value("--training-csv")) {
    std::ofstream f;
    open_or_throw(f, *path);
    f << "k,u1,y1,y2\n";  // row k: u_k and y_k (what the learner saw)
    for (std::size_t k = 0; k < r.training.u.size(); ++k) {
      f << k << "," << r.training.u[k] << "," << r.training.y[k](0) << "," << r.training.y[k](1)
        << "\n";
    }
  }
}

// Where the output-feedback K0 came from.
const char* k0_source(const experiments::OutputFeedbackLaneChangeResult& r) {
  return r.k0_from_state_gain ? "K0_state * Theta" : "--k0";
}

// --json of the output-feedback experiment: one JSON object.
void print_output_feedback_json(const experiments::LaneChangeConfig& config,
                                const experiments::OutputFeedbackLaneChangeResult& r) {
  json::Object o;
  o.str("algorithm", "output_feedback").num("n_obs", 2);
  o.str("z", "u(k-1),u(k-2),y1(k-1),y2(k-1),y1(k-2),y2(k-2)");
  o.str("discretisation", model::to_string(config.discretisation));
  o.raw("K0", json::matrix(r.k0)).str("K0_source", k0_source(r));
  o.raw("K", json::matrix(r.k_learned)).raw("K_star_Theta", json::matrix(r.k_star_theta));
  o.raw("K_star", json::matrix(r.k_star)).raw("Theta", json::matrix(r.theta));
  o.num("relative_error", r.relative_error);
  o.str("status", adp::to_string(r.status)).str("message", r.message);
  o.num("samples", r.samples).num("iterations", r.iterations).boolean("converged", r.converged);
  o.num("rank", r.rank.rank).num("rank_required", r.rank.required);
  o.num("condition", r.rank.condition);
  o.num("spectral_radius_K0", r.spectral_radius_k0);
  o.num("spectral_radius_K", r.spectral_radius_learned);
  o.num("J_K0", r.cost_k0).num("J_K", r.cost_learned).num("J_K_star_Theta", r.cost_star);
  o.num("learning_steps", config.learning_steps).num("test_steps", config.test_steps);
  std::cout << o.done() << "\n";
}

// The output-feedback experiment's summary.
void print_output_feedback_text(const experiments::LaneChangeConfig& config,
                                const experiments::OutputFeedbackLaneChangeResult& r) {
  std::cout << "simulated car   " << config.car.mass_kg << " kg at " << config.car.speed_mps
            << " m/s, t_s = " << config.car.sample_time_s << " s, "
            << model::to_string(config.discretisation) << " form\n";
  std::cout << "outputs         y = (x1 lateral displacement, x3 orientation error), N = 2\n";
  std::cout << "z               u(k-1), u(k-2), y1(k-1), y2(k-1), y1(k-2), y2(k-2)\n";
  std::cout << "training        " << config.learning_steps
            << " steps of u = -K0 z + eta from x1 = " << config.lane_width_m << " m\n";
  std::cout << "learning        " << adp::to_string(r.status) << " (" << r.message << "), "
            << r.iterations << " iterations, rank " << r.rank.rank << "/" << r.rank.required
            << ", condition " << r.rank.condition << "\n";
  std::cout << "K0 (on z)       " << row_text(r.k0) << "   (" << k0_source(r)
            << "), rho = " << r.spectral_radius_k0 << "\n";
  std::cout << "K (learned)     " << row_text(r.k_learned)
            << "   rho = " << r.spectral_radius_learned << "\n";
  std::cout << "K* Theta        " << row_text(r.k_star_theta) << "   (model, Algorithm 3)\n";
  std::cout << "||K-K*T||/||K*T|| " << r.relative_error << "\n";
  std::cout << "J over " << config.test_steps << " test steps: K0 " << r.cost_k0 << ", learned K "
            << r.cost_learned << ", K* Theta " << r.cost_star << "\n";
}

// The output-feedback experiment; `config` is the loaded simulator configuration.
int run_output_feedback(const ArgParser& p, const experiments::LaneChangeConfig& config) {
  const experiments::OutputFeedbackLaneChangeConfig c = output_feedback_config(p, config);
  experiments::OutputFeedbackLaneChangeResult r;
  try {
    r = experiments::run_output_feedback_lane_change(c);
  } catch (const std::invalid_argument& e) {
    std::cerr << "adpilot sim lane-change: error: " << e.what() << "\n";
    return 1;
  }
  write_output_feedback_csvs(p, r);
  if (p.has("--json")) {
    print_output_feedback_json(config, r);
  } else {
    print_output_feedback_text(config, r);
  }
  return r.status == adp::LearnStatus::kOk ? 0 : 1;
}

// The command line of `adpilot sim lane-change`, both experiments.
ArgParser lane_change_parser() {
  ArgParser p("adpilot sim lane-change",
              "[--config FILE] [--json] [--csv FILE] [--output-feedback [--k0 LIST] [--q LIST]]",
              "The report's full-state experiment (Fig. 7, Fig. 9) in simulation: 100 steps of\n"
              "u = -K0 x + eta on the simulated car, learn K with Algorithm 2, then run the lane\n"
              "change from the same start with K0 and with the learned K. Reports K0, K, the\n"
              "model-based optimum K*, ||K - K*||/||K*||, iterations and the cost J of eq. (7)\n"
              "of both test runs.\n\n"
              "--output-feedback (Fig. 14): the car measures only y = (lateral displacement,\n"
              "heading error); u = -K0 z + eta with z = [u(k-1), u(k-2), y(k-1), y(k-2)]\n"
              "(eq. (25)), learn K on z with Algorithm 4, test both; reports K beside the\n"
              "model-based K* Theta and J of eq. (20) of both runs.");
  p.add_option("--config", "FILE", "simulator configuration (default config/sim.yaml)");
  p.add_flag("--json", "print one JSON object instead of the summary");
  p.add_option(
      "--csv", "FILE",
      "write phase,k,x1,x2,x3,x4,u1 for training and both tests (tools/plot_lane_change.py)");
  p.add_option("--training-csv", "FILE",
               "write the training data as k,x1..x4,u1 (k,u1,y1,y2 with --output-feedback; input "
               "for adpilot learn)");
  p.add_flag("--output-feedback",
             "learn from y = (lateral displacement, heading) only, Algorithm 4 with N = 2");
  p.add_option("--n-obs", "N", "observability index (output feedback; only 2)");
  p.add_option("--k0", "LIST",
               "output feedback: K0 on z = u(k-1),u(k-2),y1(k-1),y2(k-1),y1(k-2),y2(k-2) "
               "(default: the config's full-state k0 times Theta)");
  p.add_option("--q", "LIST", "output feedback: diagonal of Q on y (default 1,1)");
  p.add_option("--eps", "E", "output feedback: stop when ||P_j - P_{j-1}||_F < E (default 1e-5)");
  return p;
}

// --csv and --training-csv of the full-state experiment.
void write_full_state_csvs(const ArgParser& p, const experiments::LaneChangeResult& r) {
  if (const auto path = p.value("--csv")) {
    std::ofstream f;
    open_or_throw(f, *path);
    f << "phase,k,x1,x2,x3,x4,u1\n";
    write_trajectory(f, "training", r.training);
    write_trajectory(f, "test_k0", r.test_k0);
    write_trajectory(f, "test_learned", r.test_learned);
  }
  if (const auto path = p.value("--training-csv")) {
    std::ofstream f;
    open_or_throw(f, *path);
    f << "k,x1,x2,x3,x4,u1\n";
    for (std::size_t k = 0; k < r.training.x.size(); ++k) {
      f << k;
      for (int i = 0; i < 4; ++i) {
        f << "," << r.training.x[k](i);
      }
      // The last row has no input applied after it; repeat 0 so the column count stays fixed.
      f << "," << (k < r.training.u.size() ? r.training.u[k] : 0.0) << "\n";
    }
  }
}

// --json of the full-state experiment: one JSON object.
void print_full_state_json(const experiments::LaneChangeConfig& config,
                           const experiments::LaneChangeResult& r) {
  json::Object o;
  o.str("discretisation", model::to_string(config.discretisation));
  o.raw("K0", json::matrix(r.k0)).raw("K", json::matrix(r.k_learned));
  o.raw("K_star", json::matrix(r.k_star)).num("relative_error", r.relative_error);
  o.str("status", adp::to_string(r.status)).str("message", r.message);
  o.num("iterations", r.iterations).boolean("converged", r.converged);
  o.num("rank", r.rank.rank).num("rank_required", r.rank.required);
  o.num("condition", r.rank.condition);
  o.num("spectral_radius_K0", r.spectral_radius_k0);
  o.num("spectral_radius_K", r.spectral_radius_learned);
  o.num("J_K0", r.cost_k0).num("J_K", r.cost_learned);
  o.num("J_inf_K0", r.cost_infinite_k0).num("J_inf_K", r.cost_infinite_learned);
  o.num("J_inf_K_star", r.cost_infinite_star);
  o.num("learning_steps", config.learning_steps).num("test_steps", config.test_steps);
  std::cout << o.done() << "\n";
}

// The full-state experiment's summary.
void print_full_state_text(const experiments::LaneChangeConfig& config,
                           const experiments::LaneChangeResult& r) {
  std::cout << "simulated car   " << config.car.mass_kg << " kg at " << config.car.speed_mps
            << " m/s, t_s = " << config.car.sample_time_s << " s, "
            << model::to_string(config.discretisation) << " form\n";
  std::cout << "training        " << config.learning_steps
            << " steps of u = -K0 x + eta from x1 = " << config.lane_width_m << " m\n";
  std::cout << "learning        " << adp::to_string(r.status) << " (" << r.message << "), "
            << r.iterations << " iterations, rank " << r.rank.rank << "/" << r.rank.required
            << ", condition " << r.rank.condition << "\n";
  std::cout << "K0              " << row_text(r.k0) << "   rho(A-BK0) = " << r.spectral_radius_k0
            << "\n";
  std::cout << "K (learned)     " << row_text(r.k_learned)
            << "   rho(A-BK) = " << r.spectral_radius_learned << "\n";
  std::cout << "K* (model)      " << row_text(r.k_star) << "\n";
  std::cout << "||K-K*||/||K*|| " << r.relative_error << "\n";
  std::cout << "J over " << config.test_steps << " test steps: K0 " << r.cost_k0 << ", learned K "
            << r.cost_learned << "\n";
  std::cout << "J, infinite horizon (x0'P x0): K0 " << r.cost_infinite_k0 << ", learned K "
            << r.cost_infinite_learned << ", K* " << r.cost_infinite_star << "\n";
}

// adpilot sim lane-change: the full-state experiment, or with --output-feedback the other one.
int run_lane_change(const std::vector<std::string>& args) {
  ArgParser p = lane_change_parser();
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  const bool output_feedback = p.has("--output-feedback");
  for (const char* o : {"--n-obs", "--k0", "--q", "--eps"}) {
    if (p.value(o) && !output_feedback) {
      throw UsageError(std::string(o) + " needs --output-feedback");
    }
  }
  const std::string config_path = p.value("--config").value_or("config/sim.yaml");
  experiments::LaneChangeConfig config;
  try {
    config = experiments::load_lane_change_config(config_path);
  } catch (const runtime::ConfigError& e) {
    std::cerr << "adpilot sim lane-change: error: " << e.what() << "\n";
    return 1;
  }
  if (output_feedback) {
    return run_output_feedback(p, config);
  }
  const experiments::LaneChangeResult r = experiments::run_lane_change(config);
  write_full_state_csvs(p, r);
  if (p.has("--json")) {
    print_full_state_json(config, r);
  } else {
    print_full_state_text(config, r);
  }
  return r.status == adp::LearnStatus::kOk ? 0 : 1;
}

int run_sim(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::cout << "usage: adpilot sim <scenario> [options]\n\n"
                 "Simulations of the report's experiments.\n\nscenarios:\n"
                 "  lane-change   full-state lane change: learn K from 100 steps, then test\n"
                 "                (--output-feedback: from lateral offset and heading only)\n";
    return args.empty() ? 2 : 0;
  }
  if (args[0] == "--version") {
    std::cout << "adpilot " << version() << "\n";
    return 0;
  }
  if (args[0] == "lane-change") {
    return run_lane_change(std::vector<std::string>(args.begin() + 1, args.end()));
  }
  throw UsageError("unknown scenario '" + args[0] + "' (see adpilot sim --help)");
}

const Registration kRegistration{"sim", "simulate the report's experiments (lane-change)",
                                 &run_sim};

}  // namespace
}  // namespace adpilot::cli
