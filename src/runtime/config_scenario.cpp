// The simulator's section (`sim:`) and its scenario file (config_reader.hpp).
#include "config_reader.hpp"

#include <iomanip>

#include "adpilot/math/constants.hpp"

using adpilot::math::kPi;

namespace adpilot::runtime::config {

namespace {

// obstacles: what the simulated depth camera sees, [{lane, position_m}].
void read_obstacles(const YamlReader& y, const Reader& r, const DaemonConfig& c, SimConfig& sim) {
  const YAML::Node& root = y.root();
  sim.obstacles.clear();
  if (has(root, "obstacles") && !root["obstacles"].IsNull()) {
    const YAML::Node obstacles = root["obstacles"];
    if (!obstacles.IsSequence()) {
      y.fail(key_node(root, "obstacles"), "obstacles", "must be a list of {lane, position_m}");
    }
    for (std::size_t i = 0; i < obstacles.size(); ++i) {
      const YAML::Node o = obstacles[i];
      const std::string op = "obstacles[" + std::to_string(i) + "]";
      if (!o.IsMap()) {
        y.fail(o, op, "must be a mapping {lane, position_m}");
      }
      r.check_keys(o, op, {"lane", "position_m"});
      SimObstacle ob;
      ob.lane = static_cast<int>(r.integer(o, op, "lane", 0, c.lane.count - 1));
      ob.position_m = r.real(o, op, "position_m", -1.0e5, 1.0e5);
      sim.obstacles.push_back(ob);
    }
  }
}

// A neighbour's speed_profile: [time_s, speed_mps] knots, times increasing.
void read_speed_profile(const YamlReader& y, const Reader& r, const DaemonConfig& c,
                        const YAML::Node& n, const std::string& p, ScriptedNeighbour& s) {
  const auto& lim = c.telemetry.limits;
  const YAML::Node prof = r.value(n, p, "speed_profile");
  const std::string pp = p + ".speed_profile";
  if (!prof.IsSequence() || prof.size() == 0) {
    r.fail_key(n, p, "speed_profile",
               "must be a non-empty list of [time_s, speed_mps] knots, times increasing");
  }
  for (std::size_t k = 0; k < prof.size(); ++k) {
    const YAML::Node knot = prof[k];
    const std::string kp = pp + "[" + std::to_string(k) + "]";
    double t = 0.0, v = 0.0;
    std::ostringstream allowed;
    allowed << "allowed: [time_s >= 0 increasing, speed_mps in [0, " << lim.max_abs_speed_mps
            << "]]";
    if (!knot.IsSequence() || knot.size() != 2 || !knot[0].IsScalar() || !knot[1].IsScalar() ||
        !YAML::convert<double>::decode(knot[0], t) || !YAML::convert<double>::decode(knot[1], v) ||
        !std::isfinite(t) || !std::isfinite(v)) {
      y.fail(knot, kp, "must be a pair [time_s, speed_mps]; " + allowed.str());
    }
    if (t < 0.0 || (!s.speed_profile.empty() && !(t > s.speed_profile.back().first))) {
      std::ostringstream m;
      m << "time " << t << " s is not after the previous knot's; " << allowed.str();
      y.fail(knot, kp, m.str());
    }
    if (v < 0.0 || v > lim.max_abs_speed_mps) {
      std::ostringstream m;
      m << "speed " << v << " m/s is out of range; " << allowed.str();
      y.fail(knot, kp, m.str());
    }
    s.speed_profile.emplace_back(t, v);
  }
}

// One scripted neighbour, its id distinct and known to telemetry.limits.known_vehicle_ids.
ScriptedNeighbour read_neighbour(const YamlReader& y, const Reader& r, const DaemonConfig& c,
                                 const YAML::Node& list, std::size_t i,
                                 std::set<std::int32_t>& ids) {
  const auto& lim = c.telemetry.limits;
  const YAML::Node n = list[i];
  const std::string p = "neighbours[" + std::to_string(i) + "]";
  if (!n.IsMap()) {
    y.fail(n, p, "must be a mapping {id, lane, start_position_m, speed_profile, ...}");
  }
  r.check_keys(n, p,
               {"id", "lane", "start_position_m", "speed_profile", "trigger_lateral_offset_m"});
  ScriptedNeighbour s;
  s.vehicle_id =
      static_cast<std::int32_t>(r.integer(n, p, "id", 0, std::numeric_limits<std::int32_t>::max()));
  bool known = false;
  for (const std::int32_t k : lim.known_vehicle_ids) {
    known = known || k == s.vehicle_id;
  }
  if (!known || !ids.insert(s.vehicle_id).second) {
    std::string list_text;
    for (const std::int32_t k : lim.known_vehicle_ids) {
      list_text += (list_text.empty() ? "" : ", ") + std::to_string(k);
    }
    r.fail_key(n, p, "id",
               std::to_string(s.vehicle_id) +
                   " is used twice or not in telemetry.limits.known_vehicle_ids; allowed: "
                   "distinct ids of [" +
                   list_text + "]");
  }
  s.lane = static_cast<int>(r.integer(n, p, "lane", 0, c.lane.count - 1));
  s.start_position_m =
      r.real(n, p, "start_position_m", -lim.max_abs_position_m, lim.max_abs_position_m);
  s.trigger_lateral_offset_m =
      r.real_or(n, p, "trigger_lateral_offset_m", 0.0, c.lane.width_m, 0.0);
  read_speed_profile(y, r, c, n, p, s);
  return s;
}

// neighbours: the scripted cars, [{id, lane, start_position_m, speed_profile, ...}].
void read_neighbours(const YamlReader& y, const Reader& r, const DaemonConfig& c, SimConfig& sim) {
  const YAML::Node& root = y.root();
  if (!has(root, "neighbours") || root["neighbours"].IsNull()) {
    return;
  }
  const YAML::Node list = root["neighbours"];
  if (!list.IsSequence()) {
    y.fail(key_node(root, "neighbours"), "neighbours",
           "must be a list of {id, lane, start_position_m, speed_profile, "
           "trigger_lateral_offset_m}");
  }
  std::set<std::int32_t> ids;
  for (std::size_t i = 0; i < list.size(); ++i) {
    sim.neighbours.push_back(read_neighbour(y, r, c, list, i, ids));
  }
}

// platoon_leader_id must be one of the scenario's neighbours (the simulator sends the leader's
// V2V from that neighbour's state), also when the scenario has none.
void check_platoon_leader(const Reader& r, const YAML::Node& root, const SimConfig& sim) {
  if (sim.platoon_leader_id >= 0) {
    bool found = false;
    for (const ScriptedNeighbour& n : sim.neighbours) {
      found = found || n.vehicle_id == sim.platoon_leader_id;
    }
    if (!found) {
      r.fail_key(root, "", "platoon_leader_id",
                 std::to_string(sim.platoon_leader_id) +
                     " is not the id of one of this scenario's neighbours");
    }
  }
}

}  // namespace

void read_scenario(const DaemonConfig& c, const std::string& path, SimConfig& sim) {
  const YamlReader y(path);
  const Reader r(y);
  y.check_sections(
      {"neighbours", "requests", "duration_s", "obstacles", "platoon_leader_id", "sim"});
  const YAML::Node& root = y.root();
  sim.scenario_path = path;
  if (has(root, "sim")) {  // on top of the configuration file's noise levels and effects
    const YAML::Node block = r.map(root, "", "sim", config_keys::kScenarioSim, false);
    read_sim_effects(r, block, "sim", sim);
  }
  sim.requests = read_requests(r, root, "requests");
  for (const ScheduledRequest& s : sim.requests) {
    if (s.after_learning && !c.control.learn) {
      r.fail_key(root, "", "requests",
                 "after_learning needs control.learn: true (no gain is ever learned)");
    }
  }
  if (has(root, "duration_s")) {
    sim.duration_s = r.real(root, "", "duration_s", 0.1, 86400.0);
  }
  sim.platoon_leader_id = -1;
  if (has(root, "platoon_leader_id")) {
    sim.platoon_leader_id = static_cast<std::int32_t>(
        r.integer(root, "", "platoon_leader_id", 0, std::numeric_limits<std::int32_t>::max()));
  }
  read_obstacles(y, r, c, sim);
  read_neighbours(y, r, c, sim);
  check_platoon_leader(r, root, sim);
}

// A scenario's platoon_leader_id turns the platoon mode on with that leader.
void apply_scenario_platoon(DaemonConfig& c, const SimConfig& sim) {
  if (sim.platoon_leader_id >= 0) {
    c.platoon.enabled = true;
    c.platoon.leader_id = sim.platoon_leader_id;
  }
}

void read_sim(const Reader& r, DaemonConfig& c) {
  const std::string p = "sim";
  const YAML::Node s = r.map(r.yaml().root(), "", p, config_keys::kSim, false);
  if (!s.IsDefined()) {
    return;
  }
  SimConfig sim;
  const std::string form = r.choice_or(s, p, "discretisation", {"zoh", "euler"}, "zoh");
  model::parse_discretisation(form, &sim.plant);
  // The offline experiment's keys: checked with the same ranges as there, not used here.
  r.integer_or(s, p, "test_steps", 1, 1000000, 1);
  r.real_or(s, p, "measurement_noise_std", 0.0, 1.0, 0.0);
  sim.seed = r.seed_or(s, p, "seed", sim.seed);
  const double ts = c.control.sample_time_s;
  sim.physics_step_s = r.real_or(s, p, "physics_step_s", 1e-5, ts, ts / 8.0);
  const double ratio = ts / sim.physics_step_s;
  if (std::abs(ratio - std::round(ratio)) > kStepRatioTolerance * std::max(1.0, ratio)) {
    std::ostringstream m;
    m << "control.sample_time_s / physics_step_s = " << std::setprecision(12) << ratio
      << " is not an integer; allowed: sample_time_s / n for an integer n >= 1";
    r.fail_key(s, p, "physics_step_s", m.str());
  }
  sim.speed_time_constant_s =
      r.real_or(s, p, "speed_time_constant_s", 0.0, 10.0, sim.speed_time_constant_s);
  sim.initial_x1_m =
      r.real_or(s, p, "initial_x1_m", -c.lane.width_m, c.lane.width_m, sim.initial_x1_m);
  sim.initial_heading_rad =
      r.real_or(s, p, "initial_heading_rad", -0.5 * kPi, 0.5 * kPi, sim.initial_heading_rad);
  sim.position_rate_hz = r.real_or(s, p, "position_rate_hz", 0.1, 1000.0, sim.position_rate_hz);
  sim.imu_rate_hz = r.real_or(s, p, "imu_rate_hz", 0.1, 10000.0, sim.imu_rate_hz);
  read_sim_effects(r, s, p, sim);
  sim.file_effects = {sim.position_noise_m, sim.gyro_noise_radps, sim.position_latency_s,
                      sim.effects};
  sim.learning_state =
      r.choice_or(s, p, "learning_state", {"estimate", "truth"}, "estimate") == "truth"
          ? SimConfig::LearningState::kTruth
          : SimConfig::LearningState::kEstimate;
  sim.neighbour_rate_hz = r.real_or(s, p, "neighbour_rate_hz", 0.1, 1000.0, sim.neighbour_rate_hz);
  sim.depth_rate_hz = r.real_or(s, p, "depth_rate_hz", 0.1, 1000.0, sim.depth_rate_hz);
  sim.depth_max_range_m = r.real_or(s, p, "depth_max_range_m", 0.1,
                                    c.telemetry.limits.max_depth_range_m, sim.depth_max_range_m);
  sim.duration_s = r.real_or(s, p, "duration_s", 0.1, 86400.0, sim.duration_s);
  if (has(s, "scenario")) {
    const std::string file = r.string(s, p, "scenario", false);
    const std::string path =
        file.front() == '/' ? file : directory_of(r.yaml().path()) + "/" + file;
    read_scenario(c, path, sim);
    apply_scenario_platoon(c, sim);
  }
  c.sim = sim;
}

}  // namespace adpilot::runtime::config

namespace adpilot::runtime {

void load_scenario(const std::string& path, DaemonConfig& config) {
  if (!config.sim) {
    throw ConfigError(config.source_path + ": no `sim:` section, so no scenario can be loaded");
  }
  SimConfig sim = *config.sim;
  sim.neighbours.clear();
  sim.requests.clear();
  // The previous scenario's `sim:` block no longer applies: back to the configuration file's.
  sim.position_noise_m = sim.file_effects.position_noise_m;
  sim.gyro_noise_radps = sim.file_effects.gyro_noise_radps;
  sim.position_latency_s = sim.file_effects.position_latency_s;
  sim.effects = sim.file_effects.effects;
  config::read_scenario(config, path, sim);
  config::apply_scenario_platoon(config, sim);
  config.sim = sim;
}

}  // namespace adpilot::runtime
