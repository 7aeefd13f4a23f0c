// The car-following runs of the report's §2.5: a platoon of followers behind the leader (the
// cost J and the string-stability norms (79)-(80)), and friction changes with re-learning and a
// watched trial (Fig. 29).
#include <cmath>
#include <string>
#include <vector>

#include "adpilot/experiments/follow_simulation.hpp"
#include "follow_sim_detail.hpp"

namespace adpilot::experiments {

using detail::finite;
using detail::MetricsAccumulator;
using detail::place_behind;
using detail::push_row;

// ---------------------------------------------------------------------------------------------
namespace {

// The followers at rest in their places: each behind its predecessor as the controller's spacing
// policy wants it, the first one `lane_offset_m` off the path.
std::vector<FollowerPlant> place_platoon(const LeaderTrack& leader,
                                         const follow::FollowerController& controller,
                                         const RunOptions& o) {
  std::vector<FollowerPlant> plants;
  follow::LeaderState pred = leader.at(0.0);
  for (int i = 0; i < o.followers; ++i) {
    const follow::VehicleState f = place_behind(pred, controller, i == 0 ? o.lane_offset_m : 0.0);
    plants.emplace_back(o.plant, f);
    follow::LeaderState next;
    static_cast<follow::VehicleState&>(next) = f;
    next.curvature_1pm = pred.curvature_1pm;
    pred = next;
  }
  return plants;
}

void set_platoon_columns(int n, Trace* trace) {
  trace->columns = {"t", "xL", "yL"};
  for (int i = 1; i <= n; ++i) {
    for (const char* c : {"x", "y", "z1", "z2", "e3", "e4", "e5", "e6", "ue1", "ue2"}) {
      trace->columns.push_back(std::string(c) + std::to_string(i));
    }
  }
}

std::vector<double> platoon_row(double t, const follow::LeaderState& lead,
                                const std::vector<FollowerPlant>& plants,
                                const std::vector<follow::ControlOutput>& outs) {
  std::vector<double> row = {t, lead.x_m, lead.y_m};
  for (std::size_t i = 0; i < plants.size(); ++i) {
    const follow::VehicleState s = plants[i].state();
    row.push_back(s.x_m);
    row.push_back(s.y_m);
    for (int j = 0; j < 6; ++j)
      row.push_back(outs[i].e(j));
    row.push_back(outs[i].u_e(0));
    row.push_back(outs[i].u_e(1));
  }
  return row;
}

}  // namespace

RunResult run_platoon(const LeaderTrack& leader, const follow::FollowerController& controller,
                      const RunOptions& o, Trace* trace) {
  RunResult result;
  if (o.followers < 1 || o.followers > 64) {
    result.message = "followers must be in 1..64";
    return result;
  }
  if (!std::isfinite(o.duration_s) || !(o.duration_s > 0.0) || !std::isfinite(o.step_s) ||
      !(o.step_s > 0.0)) {
    result.message = "duration and step must be finite and > 0";
    return result;
  }
  const int n = o.followers;
  std::vector<FollowerPlant> plants = place_platoon(leader, controller, o);
  std::vector<MetricsAccumulator> metrics(static_cast<std::size_t>(n),
                                          MetricsAccumulator(o.q, o.r));
  std::vector<follow::FollowInput> last_u(static_cast<std::size_t>(n), follow::FollowInput::Zero());
  if (trace) {
    set_platoon_columns(n, trace);
  }
  const int steps = static_cast<int>(std::lround(o.duration_s / o.step_s));
  std::size_t next_change = 0;
  std::vector<follow::ControlOutput> outs(static_cast<std::size_t>(n));
  for (int k = 0; k < steps; ++k) {
    const double t = k * o.step_s;
    while (next_change < o.friction_schedule.size() &&
           o.friction_schedule[next_change].first <= t) {
      for (auto& p : plants)
        p.set_friction_scale(o.friction_schedule[next_change].second);
      ++next_change;
    }
    const follow::LeaderState lead = leader.at(t);
    follow::LeaderState l = lead;
    for (int i = 0; i < n; ++i) {
      const follow::VehicleState s = plants[i].state();
      outs[i] = controller.compute(l, s);
      if (!outs[i].ok) {
        result.message = "controller failed (non-finite state or singular ĝ) for follower " +
                         std::to_string(i + 1) + " at t = " + std::to_string(t) + " s";
        return result;
      }
      metrics[i].add(o.step_s, outs[i].e, outs[i].u_e);
      // The next car hears this one (V2V): its state, last acceleration and the curvature.
      follow::LeaderState next;
      static_cast<follow::VehicleState&>(next) = s;
      next.accel_mps2 = last_u[i](0);
      next.curvature_1pm = l.curvature_1pm;
      l = next;
    }
    if (trace && k % trace->every_steps == 0) {
      push_row(trace, platoon_row(t, lead, plants, outs));
    }
    for (int i = 0; i < n; ++i) {
      last_u[i] = plants[i].applied(outs[i].u);
      plants[i].step(outs[i].u, o.step_s);
      if (!finite(plants[i].state())) {
        result.message =
            "follower " + std::to_string(i + 1) + " diverged at t = " + std::to_string(t) + " s";
        return result;
      }
    }
  }
  for (const auto& m : metrics)
    result.followers.push_back(m.metrics());
  result.ok = true;
  return result;
}

// ---------------------------------------------------------------------------------------------
namespace {

// Fig. 29's two cars on the same road through a friction schedule: `adaptive` re-learns at the
// start of each segment (Algorithm 6 on the fly, then a watched trial with revert), `fixed` keeps
// the initial controller.
class FrictionRun {
 public:
  FrictionRun(const LeaderTrack& leader, const follow::FollowerController& initial,
              const TrainingOptions& training, const follow::PolicyIterationOptions& pi,
              const RunOptions& o, Trace* trace)
      : leader_(leader),
        initial_(initial),
        training_(training),
        pi_(pi),
        o_(o),
        trace_(trace),
        adaptive_(o.plant, place_behind(leader.at(0.0), initial, 0.0)),
        fixed_(o.plant, place_behind(leader.at(0.0), initial, 0.0)),
        current_(initial) {}

  // One segment; empty when it ran to its end, else why the run stops.
  std::string segment(FrictionSegment& s) {
    adaptive_.set_friction_scale(s.friction_scale);
    fixed_.set_friction_scale(s.friction_scale);
    double t = s.start_s;
    Trial trial{current_, adaptive_};
    const double learn_span = training_.phase_one_s + training_.phase_two_s;
    if (s.start_s + learn_span < s.end_s) {
      if (std::string e = relearn(s, t, trial); !e.empty()) {
        return e;
      }
    }
    if (!drive_fixed(s.start_s, t)) {
      return "fixed controller failed";
    }
    return drive(s, t, trial);
  }

 private:
  // The controller that ran before a re-learned one, and the unchanged car that shows what the
  // old controller would have done from the same start.
  struct Trial {
    follow::FollowerController previous;
    FollowerPlant probe;
    bool updated = false;
    bool on_trial = false;  // a replaced controller is watched until the segment ends
  };

  // The fixed car drives the collection window too, without exploration.
  bool drive_fixed(double from, double to) {
    for (double tt = from; tt < to - 0.5 * o_.step_s; tt += o_.step_s) {
      const follow::ControlOutput c = initial_.compute(leader_.at(tt), fixed_.state());
      if (!c.ok) {
        return false;
      }
      fixed_.step(c.u, o_.step_s);
    }
    return true;
  }

  // Collects on the fly from t (advanced to the end of the collection) and learns; a converged
  // result replaces the controller on trial.
  std::string relearn(FrictionSegment& s, double& t, Trial& trial) {
    TrainingData d = collect_on_the_fly(training_, leader_, adaptive_, &t, current_, nullptr);
    if (!d.ok) {
      return "re-learning at t = " + std::to_string(s.start_s) + " s: " + d.message;
    }
    follow::PolicyIterationOptions pi_now = pi_;
    if (current_.learned()) {
      pi_now.policy_prior = current_.weights();  // directions the new data do not excite
    }
    const follow::PolicyIterationResult r = learn_policy(d.policy_data, pi_now);
    s.relearned_at_s = t;
    s.iterations = r.iterations;
    s.converged = r.converged;
    s.rank = r.rank;
    s.unknowns = r.unknowns;
    s.value_rank = r.value_rank;
    s.policy_rank = r.policy_rank;
    s.condition = r.condition;
    s.policy_condition = r.policy_condition;
    trial.updated = true;
    if (r.ok && r.converged) {
      trial.previous = current_;
      current_ = follow::FollowerController(d.feedforward.model, initial_.spacing(), r.mu);
      trial.on_trial = true;
    } else {
      s.relearn_message = r.message.empty() ? "not converged" : r.message;
    }
    trial.probe = adaptive_;
    return {};
  }

  // Drives both cars (and the probe) to the segment's end, watching a controller on trial.
  std::string drive(FrictionSegment& s, double t, Trial& trial) {
    MetricsAccumulator after(o_.q, o_.r), same(o_.q, o_.r), same_start(o_.q, o_.r);
    double limit_z_m = o_.revert_z_m, limit_e3_rad = o_.revert_e3_rad;
    if (trial.on_trial) {
      const follow::ControlOutput c0 = current_.compute(leader_.at(t), adaptive_.state());
      if (c0.ok) {
        limit_z_m += c0.e.head<2>().norm();
        limit_e3_rad += std::abs(c0.e(2));
      }
      s.trial_limit_z_m = limit_z_m;
      s.trial_limit_e3_rad = limit_e3_rad;
    }
    for (int k = 0; t < s.end_s - 0.5 * o_.step_s; t += o_.step_s, ++k) {
      const follow::LeaderState l = leader_.at(t);
      follow::ControlOutput c = current_.compute(l, adaptive_.state());
      if (trial.on_trial &&
          (!c.ok || !(c.e.head<2>().norm() <= limit_z_m) || !(std::abs(c.e(2)) <= limit_e3_rad))) {
        // The trial failed: back to the controller that ran before (failure policy: a learned
        // controller is used only while it behaves).
        current_ = trial.previous;
        trial.on_trial = false;
        s.reverted_at_s = t;
        s.relearn_message =
            "reverted at t = " + std::to_string(t) + " s (|z| or |e3| over the limit)";
        c = current_.compute(l, adaptive_.state());
      }
      const follow::ControlOutput cf = initial_.compute(l, fixed_.state());
      const follow::ControlOutput cp =
          trial.updated ? initial_.compute(l, trial.probe.state()) : cf;
      if (!c.ok || !cf.ok || !cp.ok) {
        return "controller failed at t = " + std::to_string(t) + " s";
      }
      if (trial.updated) {
        after.add(o_.step_s, c.e, c.u_e);
        same.add(o_.step_s, cf.e, cf.u_e);
        same_start.add(o_.step_s, cp.e, cp.u_e);
        trial.probe.step(cp.u, o_.step_s);
      }
      if (trace_ && k % trace_->every_steps == 0) {
        push_row(trace_, {t, s.friction_scale, c.e(0), c.e(1), c.e(2), c.e(3), c.e(4), c.e(5),
                          cf.e(0), cf.e(1)});
      }
      adaptive_.step(c.u, o_.step_s);
      fixed_.step(cf.u, o_.step_s);
      if (!finite(adaptive_.state()) || !finite(fixed_.state()) || !finite(trial.probe.state())) {
        return "a follower diverged at t = " + std::to_string(t) + " s";
      }
    }
    s.after_update = after.metrics();
    s.same_window_no_update = same.metrics();
    s.same_start_fixed = same_start.metrics();
    return {};
  }

  const LeaderTrack& leader_;
  const follow::FollowerController& initial_;
  const TrainingOptions& training_;
  const follow::PolicyIterationOptions& pi_;
  const RunOptions& o_;
  Trace* trace_;
  FollowerPlant adaptive_;
  FollowerPlant fixed_;
  follow::FollowerController current_;
};

}  // namespace

FrictionResult run_friction(const LeaderTrack& leader, const follow::FollowerController& initial,
                            const TrainingOptions& training,
                            const follow::PolicyIterationOptions& pi, const RunOptions& o,
                            Trace* trace) {
  FrictionResult result;
  if (o.friction_schedule.empty()) {
    result.message = "friction schedule is empty";
    return result;
  }
  if (trace) {
    trace->columns = {"t", "mu_scale", "z1", "z2", "e3", "e4", "e5", "e6", "fixed_z1", "fixed_z2"};
  }
  FrictionRun run(leader, initial, training, pi, o, trace);
  for (std::size_t seg = 0; seg < o.friction_schedule.size(); ++seg) {
    FrictionSegment s;
    s.start_s = o.friction_schedule[seg].first;
    s.end_s =
        seg + 1 < o.friction_schedule.size() ? o.friction_schedule[seg + 1].first : o.duration_s;
    s.friction_scale = o.friction_schedule[seg].second;
    if (std::string e = run.segment(s); !e.empty()) {
      result.message = e;
      return result;
    }
    result.segments.push_back(s);
  }
  result.ok = true;
  return result;
}

}  // namespace adpilot::experiments
