// adpilot follow's scenarios: Algorithm 6 training, the road, platoon, oscillating-leader and
// friction-change runs, their JSON and text reports and CSV traces.
#include "follow_scenarios.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <stdexcept>

#include "adpilot/json.hpp"

namespace adpilot::cli::follow_cli {
namespace {

using experiments::Trace;
using follow::FollowerController;
using follow::PolicyIterationOptions;
using follow::PolicyIterationResult;
using Behaviour = experiments::TrainingOptions::Behaviour;

constexpr double kReportJInitial = 622.6262;
constexpr double kReportJLearned = 43.6067;
constexpr int kReportIterations = 20;

struct Learned {
  experiments::TrainingData data;
  PolicyIterationResult pi;
};

PolicyIterationResult relearn(const Settings& settings, const experiments::TrainingData& d,
                              double q_scale) {
  PolicyIterationOptions o;
  o.q = q_scale * follow::Matrix6d::Identity();
  o.policy_constant = settings.policy_constant;
  PolicyIterationResult r = follow::learn_policy(d.policy_data, o);
  if (!r.ok) {
    throw std::runtime_error("policy iteration (Q = " + json::number(q_scale) +
                             " I6) failed: " + r.message);
  }
  return r;
}

Learned train(const Settings& settings, const experiments::TrainingOptions& t, double q_scale,
              Trace* trace) {
  Learned l;
  l.data = experiments::collect_training_data(t, trace);
  if (!l.data.ok) {
    throw std::runtime_error("training data collection failed: " + l.data.message);
  }
  l.pi = relearn(settings, l.data, q_scale);
  return l;
}

FollowerController initial_controller(const experiments::TrainingData& d,
                                      const follow::SpacingPolicy& s) {
  return FollowerController(d.feedforward.model, s, d.initial);
}

FollowerController learned_controller(const experiments::TrainingData& d,
                                      const follow::SpacingPolicy& s,
                                      const PolicyIterationResult& r) {
  return FollowerController(d.feedforward.model, s, r.mu);
}

experiments::RunResult run_or_throw(const experiments::LeaderTrack& leader,
                                    const FollowerController& c, const experiments::RunOptions& o,
                                    Trace* trace, const char* what) {
  experiments::RunResult r = experiments::run_platoon(leader, c, o, trace);
  if (!r.ok) {
    throw std::runtime_error(std::string(what) + ": " + r.message);
  }
  return r;
}

std::string metrics_json(const experiments::FollowerMetrics& m) {
  json::Object o;
  o.num("J", m.cost).num("z_norm_eq80", m.z_norm_report).num("z_norm_l2", m.z_norm_l2);
  o.num("input_energy", m.input_energy).num("max_abs_z", m.max_abs_z);
  std::vector<double> mx(m.max_abs_error.data(), m.max_abs_error.data() + 6);
  std::vector<double> fe(m.final_error.data(), m.final_error.data() + 6);
  o.raw("max_abs_e", json::array(mx)).raw("final_e", json::array(fe));
  return o.done();
}

std::string training_json(const Learned& l) {
  json::Object o;
  const auto& ff = l.data.feedforward;
  o.num("phase_one_intervals", ff.intervals).num("phase_one_rank", ff.rank);
  o.num("phase_one_condition", ff.condition).num("phase_one_residual_rms", ff.residual_rms);
  o.raw("W_f", json::matrix(ff.model.wf)).raw("W_g", json::matrix(ff.model.wg));
  o.num("phase_two_intervals", l.data.policy_data.intervals());
  o.num("phase_two_unknowns", l.pi.unknowns).num("phase_two_rank", l.pi.rank);
  o.num("phase_two_condition", l.pi.condition);
  o.num("iterations", l.pi.iterations).boolean("converged", l.pi.converged);
  o.raw("mu", json::matrix(l.pi.mu));  // α̂ = μᵀΦ_α (tools/sumo evaluates it)
  o.num("initial_gain_per_s", l.data.initial.gain_per_s);
  o.raw("mu_norms", json::array(l.pi.mu_norms)).raw("rho_norms", json::array(l.pi.rho_norms));
  std::vector<double> changes(l.pi.mu_changes.begin() + (l.pi.mu_changes.empty() ? 0 : 1),
                              l.pi.mu_changes.end());
  o.raw("mu_changes", json::array(changes));
  return o.done();
}

void write_csv(const std::string& path, const Trace& t) {
  std::ofstream f(path);
  if (!f) {
    throw std::runtime_error(path + ": cannot open for writing");
  }
  f << std::setprecision(10);
  for (std::size_t i = 0; i < t.columns.size(); ++i)
    f << (i ? "," : "") << t.columns[i];
  f << "\n";
  for (const auto& row : t.rows) {
    for (std::size_t i = 0; i < row.size(); ++i)
      f << (i ? "," : "") << row[i];
    f << "\n";
  }
  if (!f) {
    throw std::runtime_error(path + ": write failed");
  }
}

// Two traces of the same length side by side, the second's columns prefixed.
Trace merge(const Trace& a, const Trace& b, const std::string& prefix) {
  Trace m = a;
  for (std::size_t i = 1; i < b.columns.size(); ++i)
    m.columns.push_back(prefix + b.columns[i]);
  for (std::size_t r = 0; r < m.rows.size() && r < b.rows.size(); ++r) {
    m.rows[r].insert(m.rows[r].end(), b.rows[r].begin() + 1, b.rows[r].end());
  }
  return m;
}

// The policy iteration options of the friction re-learning, from the settings.
PolicyIterationOptions relearning_policy_options(const Settings& settings) {
  PolicyIterationOptions pi;
  pi.policy_constant = settings.policy_constant;
  // On-the-fly data leave a dozen Φ_V directions unexcited (|e3| ≈ 0.01 rad): solve (74) by
  // variable projection, with phase one's relative SVD threshold for the value block.
  pi.value_svd_threshold = settings.value_svd_threshold;
  pi.policy_svd_threshold =
      settings.value_svd_threshold > 0.0 ? settings.policy_svd_threshold : 0.0;
  pi.max_iterations = settings.relearn_max_iterations;
  return pi;
}

// The on-the-fly data collection of the friction re-learning: relearning_options with the
// command line's overrides.
experiments::TrainingOptions relearning_training(const Common& c) {
  experiments::TrainingOptions on_the_fly = experiments::relearning_options(c.training);
  if (c.settings.relearn_max_frequency_radps > 0.0)
    on_the_fly.max_frequency_radps = c.settings.relearn_max_frequency_radps;
  if (c.settings.relearn_amplitude_scale > 0.0)
    on_the_fly.phase_two_amplitude =
        c.training.phase_two_amplitude * c.settings.relearn_amplitude_scale;
  if (c.settings.relearn_phase_two_s > 0.0)
    on_the_fly.phase_two_s = c.settings.relearn_phase_two_s;
  if (c.settings.relearn_collection == "running")
    on_the_fly.on_the_fly_behaviour = Behaviour::running;
  else if (c.settings.relearn_collection == "line12")
    on_the_fly.on_the_fly_behaviour = Behaviour::line12;
  else if (c.settings.relearn_collection == "fl")
    on_the_fly.on_the_fly_behaviour = Behaviour::feedback_linearisation;
  if (c.settings.relearn_warm)
    on_the_fly.on_the_fly_warm_start = true;
  if (c.settings.relearn_fl_gain_per_s > 0.0)
    on_the_fly.initial_gain_per_s = c.settings.relearn_fl_gain_per_s;
  return on_the_fly;
}

// One friction segment as a JSON object: its re-learning and the three costs compared.
std::string segment_json(const experiments::FrictionSegment& s) {
  return json::Object()
      .num("start_s", s.start_s)
      .num("friction_scale", s.friction_scale)
      .num("relearned_at_s", s.relearned_at_s)
      .num("reverted_at_s", s.reverted_at_s)
      .num("trial_limit_z_m", s.trial_limit_z_m)
      .num("iterations", s.iterations)
      .boolean("converged", s.converged)
      .num("rank", s.rank)
      .num("unknowns", s.unknowns)
      .num("value_rank", s.value_rank)
      .num("policy_rank", s.policy_rank)
      .num("condition", s.condition)
      .num("policy_condition", s.policy_condition)
      .boolean("replaced", s.relearn_message.empty())
      .str("relearn_message", s.relearn_message)
      .raw("relearned", metrics_json(s.after_update))
      .raw("fixed", metrics_json(s.same_window_no_update))
      .raw("fixed_same_start", metrics_json(s.same_start_fixed))
      .done();
}

}  // namespace

// circle (Fig. 24) and mixed (Fig. 25): initial vs learned controller on one road.
int road_test(const Common& c, bool mixed) {
  const Learned l = train(c.settings, c.training, 10.0, nullptr);
  const auto& sp = c.training.spacing;
  const experiments::LeaderTrack leader =
      mixed ? experiments::LeaderTrack(follow::mixed_road_path(), experiments::SpeedProfile{20.0})
            : experiments::LeaderTrack(follow::circle_path(50.0, 50.0, 51.6),
                                       experiments::SpeedProfile{20.0});
  experiments::RunOptions o;
  o.step_s = c.settings.step_s;
  o.duration_s = mixed ? 60.0 : 10.0;
  o.plant = c.training.plant;
  Trace ti, tl;
  const auto ri =
      run_or_throw(leader, initial_controller(l.data, sp), o, &ti, "initial controller");
  const auto rl =
      run_or_throw(leader, learned_controller(l.data, sp, l.pi), o, &tl, "learned controller");
  double steer_hat = 0.0, slip_hat = 0.0, steer = 0.0, slip = 0.0;
  const double w = 20.0 / 51.6;
  l.data.feedforward.model.feedforward(20.0, w, &steer_hat, &slip_hat);
  model::reduced_steady_state(model::reduced_coefficients(c.training.plant.params), 20.0, w, &steer,
                              &slip);
  if (!c.csv.empty()) {
    write_csv(c.csv, merge(tl, ti, "init_"));
  }
  const double ji = ri.followers[0].cost, jl = rl.followers[0].cost;
  if (c.json) {
    json::Object obj;
    obj.str("scenario", mixed ? "mixed" : "circle");
    obj.num("J_initial", ji).num("J_learned", jl).num("iterations", l.pi.iterations);
    obj.boolean("converged", l.pi.converged);
    obj.raw("report", json::Object()
                          .num("J_initial", mixed ? NAN : kReportJInitial)
                          .num("J_learned", mixed ? NAN : kReportJLearned)
                          .num("iterations", kReportIterations)
                          .done());
    obj.raw("feedforward_at_20mps_r51.6", json::Object()
                                              .num("u2d_learned", steer_hat)
                                              .num("u2d_model", steer)
                                              .num("beta_d_learned", slip_hat)
                                              .num("beta_d_model", slip)
                                              .done());
    obj.raw("initial", metrics_json(ri.followers[0])).raw("learned", metrics_json(rl.followers[0]));
    obj.raw("training", training_json(l));
    std::cout << obj.done() << "\n";
  } else {
    std::cout << (mixed ? "mixed road (Fig. 25), 60 s" : "circle r = 51.6 m (Fig. 24), 10 s")
              << ", v_L = 20 m/s, Q = 10 I6, R = I2\n";
    std::cout << "  J initial   " << ji << (mixed ? "" : "   (report 622.6262)") << "\n";
    std::cout << "  J learned   " << jl << (mixed ? "" : "   (report 43.6067)") << "\n";
    std::cout << "  iterations  " << l.pi.iterations
              << (l.pi.converged ? " (converged)" : " (NOT converged)") << "   (report 20)\n";
    std::cout << "  u2d, beta_d learned " << steer_hat << ", " << slip_hat << "  model (38) "
              << steer << ", " << slip << "\n";
    std::cout << "  max |z| initial " << ri.followers[0].max_abs_z << " m, learned "
              << rl.followers[0].max_abs_z << " m\n";
  }
  return 0;
}

int platoon(const Common& c) {
  experiments::TrainingData data = experiments::collect_training_data(c.training, nullptr);
  if (!data.ok)
    throw std::runtime_error("training data collection failed: " + data.message);
  const experiments::LeaderTrack leader(follow::circle_path(50.0, 50.0, 51.6),
                                        experiments::SpeedProfile{20.0});
  experiments::RunOptions o;
  o.step_s = c.settings.step_s;
  o.duration_s = 20.0;
  o.followers = 7;
  o.plant = c.training.plant;
  Trace table;
  table.columns = {"Q", "vehicle", "z_norm_eq80", "z_norm_l2"};
  json::Object obj;
  obj.str("scenario", "platoon").num("vehicles", 7);
  std::string per_q = "[";
  bool all_stable = true;
  if (!c.json)
    std::cout << "platoon of 7 on the circle r = 51.6 m, 20 s, (79)-(80)\n";
  for (const double q : {0.1, 1.0, 10.0, 100.0}) {
    const PolicyIterationResult r = relearn(c.settings, data, q);
    o.q = q * follow::Matrix6d::Identity();
    const auto run = run_or_throw(leader, learned_controller(data, c.training.spacing, r), o,
                                  nullptr, "platoon");
    std::vector<double> n80, nl2;
    bool s80 = true, sl2 = true;
    for (std::size_t i = 0; i < run.followers.size(); ++i) {
      n80.push_back(run.followers[i].z_norm_report);
      nl2.push_back(run.followers[i].z_norm_l2);
      if (i > 0 && n80[i] > n80[i - 1])
        s80 = false;
      if (i > 0 && nl2[i] > nl2[i - 1])
        sl2 = false;
      table.rows.push_back({q, double(i + 1), n80[i], nl2[i]});
    }
    all_stable = all_stable && s80 && sl2;
    per_q += (per_q.size() > 1 ? "," : "") + json::Object()
                                                 .num("Q", q)
                                                 .num("iterations", r.iterations)
                                                 .boolean("converged", r.converged)
                                                 .raw("z_norm_eq80", json::array(n80))
                                                 .raw("z_norm_l2", json::array(nl2))
                                                 .boolean("string_stable_eq80", s80)
                                                 .boolean("string_stable_l2", sl2)
                                                 .done();
    if (!c.json) {
      std::cout << "  Q = " << q << " I6 (" << r.iterations << " iterations)\n    eq. (80) ∫|z|dt:";
      for (double v : n80)
        std::cout << " " << v;
      std::cout << (s80 ? "   (79) holds" : "   (79) fails") << "\n    l2 √∫|z|²dt:   ";
      for (double v : nl2)
        std::cout << " " << v;
      std::cout << (sl2 ? "   (79) holds" : "   (79) fails") << "\n";
    }
  }
  obj.raw("results", per_q + "]").boolean("string_stable", all_stable);
  if (!c.csv.empty())
    write_csv(c.csv, table);
  if (c.json)
    std::cout << obj.done() << "\n";
  return 0;
}

int oscillating(const Common& c) {
  experiments::TrainingData data = experiments::collect_training_data(c.training, nullptr);
  if (!data.ok)
    throw std::runtime_error("training data collection failed: " + data.message);
  const experiments::LeaderTrack leader(follow::circle_path(50.0, 50.0, 101.6),
                                        experiments::SpeedProfile{10.0, 10.0, 2.0});
  experiments::RunOptions o;
  o.step_s = c.settings.step_s;
  o.duration_s = 20.0;
  o.lane_offset_m = 0.0;
  o.plant = c.training.plant;
  json::Object obj;
  obj.str("scenario", "oscillating");
  Trace merged;
  if (!c.json)
    std::cout << "circle r = 101.6 m, v_L = 10 + 10 sin 2t, 20 s\n";
  for (const double q : {0.5, 10.0}) {
    const PolicyIterationResult r = relearn(c.settings, data, q);
    o.q = q * follow::Matrix6d::Identity();
    Trace t;
    const auto run =
        run_or_throw(leader, learned_controller(data, c.training.spacing, r), o, &t, "oscillating");
    merged = merged.columns.empty() ? t : merge(merged, t, "q10_");
    obj.raw(q == 0.5 ? "Q0.5" : "Q10", metrics_json(run.followers[0]));
    if (!c.json) {
      const auto& m = run.followers[0];
      std::cout << "  Q = " << q << " I6: l2 |z| " << m.z_norm_l2 << ", max |z| " << m.max_abs_z
                << " m, int |u_e|^2 " << m.input_energy << "\n";
    }
  }
  if (!c.csv.empty())
    write_csv(c.csv, merged);
  if (c.json)
    std::cout << obj.done() << "\n";
  return 0;
}

// friction (Fig. 29): mu x 0.9 -> 0.7 -> 0.5 on the circle r = 100 m; the learned controller
// re-learns after each change.
int friction(const Common& c) {
  const Learned l = train(c.settings, c.training, 10.0, nullptr);
  const experiments::LeaderTrack leader(follow::circle_path(50.0, 50.0, 100.0),
                                        experiments::SpeedProfile{20.0});
  experiments::RunOptions o;
  o.step_s = c.settings.step_s;
  o.duration_s = 90.0;
  o.plant = c.training.plant;
  o.friction_schedule = {{0.0, 0.9}, {30.0, 0.7}, {60.0, 0.5}};
  const PolicyIterationOptions pi = relearning_policy_options(c.settings);
  Trace t;
  const experiments::TrainingOptions on_the_fly = relearning_training(c);
  const auto r = experiments::run_friction(
      leader, learned_controller(l.data, c.training.spacing, l.pi), on_the_fly, pi, o, &t);
  if (!r.ok)
    throw std::runtime_error("friction scenario: " + r.message);
  if (!c.csv.empty())
    write_csv(c.csv, t);
  json::Object obj;
  obj.str("scenario", "friction");
  obj.str("collection", on_the_fly.on_the_fly_behaviour == Behaviour::running  ? "running"
                        : on_the_fly.on_the_fly_behaviour == Behaviour::line12 ? "line12"
                                                                               : "fl");
  obj.num("phase_two_m1", on_the_fly.phase_two_amplitude(0));
  obj.num("phase_two_m2", on_the_fly.phase_two_amplitude(1));
  std::string segs = "[";
  for (const auto& s : r.segments) {
    segs += (segs.size() > 1 ? "," : "") + segment_json(s);
    if (!c.json) {
      std::cout << "  mu x " << s.friction_scale << " from " << s.start_s << " s: re-learned at "
                << s.relearned_at_s << " s (" << s.iterations << " iterations"
                << (s.relearn_message.empty() ? ", replaced" : ", kept: " + s.relearn_message)
                << "); J after update " << s.after_update.cost
                << " vs fixed controller from the same state " << s.same_start_fixed.cost
                << " (fixed car " << s.same_window_no_update.cost << ")\n";
    }
  }
  obj.raw("segments", segs + "]");
  if (c.json)
    std::cout << obj.done() << "\n";
  return 0;
}

}  // namespace adpilot::cli::follow_cli
