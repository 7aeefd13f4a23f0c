// Section readers of the configuration (config_reader.hpp): telemetry, runtime, storage.
#include "config_reader.hpp"

namespace adpilot::runtime::config {

namespace {

// telemetry.outputs (name, rate, enabled per message) and telemetry.inputs (channel names).
void read_channels(const Reader& r, const YAML::Node& t, telemetry::TelemetryConfig& v,
                   std::vector<Field>& f) {
  const std::string p = "telemetry";
  const YAML::Node outs =
      r.map(t, p, "outputs",
            {"vehicle_state", "actuator_command", "adp_status", "gap_status", "health"}, false);
  for (std::size_t i = 0; i < telemetry::kOutputCount; ++i) {
    const std::string name = telemetry::to_string(static_cast<telemetry::Output>(i));
    const std::string op = p + ".outputs." + name;
    const YAML::Node o =
        r.map(outs, p + ".outputs", name, {"name", "max_rate_hz", "enabled"}, false);
    auto& out = v.outputs[i];
    out.name = r.string_or(o, op, "name", true, out.name);
    out.max_rate_hz = r.any_real_or(o, op, "max_rate_hz", out.max_rate_hz);
    out.enabled = r.flag_or(o, op, "enabled", out.enabled);
    f.push_back({op + ".max_rate_hz", o, op, "max_rate_hz"});
    f.push_back({op + ":", o, op, "name"});
  }
  const YAML::Node ins = r.map(t, p, "inputs", {"neighbours", "command", "depth", "leader"}, false);
  for (std::size_t i = 0; i < telemetry::kInputCount; ++i) {
    const std::string name = telemetry::to_string(static_cast<telemetry::Input>(i));
    v.inputs[i] = r.string_or(ins, p + ".inputs", name, true, v.inputs[i]);
    f.push_back({p + ".inputs." + name, ins, p + ".inputs", name});
  }
}

// telemetry.limits: the inbound validation's ids, ranges and ages (telemetry/validate.hpp).
YAML::Node read_limits(const Reader& r, const YAML::Node& t, const DaemonConfig& c,
                       telemetry::TelemetryConfig& v, std::vector<Field>& f) {
  const std::string p = "telemetry";
  const std::string lp = p + ".limits";
  const std::initializer_list<const char*> limit_keys = {
      "own_vehicle_id",        "known_vehicle_ids",  "known_roadside_ids", "lane_count",
      "max_abs_position_m",    "max_abs_speed_mps",  "max_abs_accel_mps2", "max_depth_range_m",
      "max_age_us_neighbours", "max_age_us_command", "max_age_us_depth",   "max_age_us_leader",
      "max_future_us",         "max_rate_hz"};
  const YAML::Node l = r.map(t, p, "limits", limit_keys, false);
  telemetry::InboundLimits& lim = v.limits;
  const long max_id = std::numeric_limits<std::int32_t>::max();
  lim.own_vehicle_id = static_cast<std::int32_t>(
      r.integer_or(l, lp, "own_vehicle_id", 0, max_id, lim.own_vehicle_id));
  std::vector<int> ids(lim.known_vehicle_ids.begin(), lim.known_vehicle_ids.end());
  ids = r.integers_or(l, lp, "known_vehicle_ids", 0, max_id, ids);
  lim.known_vehicle_ids.assign(ids.begin(), ids.end());
  ids.assign(lim.known_roadside_ids.begin(), lim.known_roadside_ids.end());
  ids = r.integers_or(l, lp, "known_roadside_ids", 0, max_id, ids);
  lim.known_roadside_ids.assign(ids.begin(), ids.end());
  for (const std::int32_t id : lim.known_vehicle_ids) {
    if (id == lim.own_vehicle_id) {
      r.fail_key(l, lp, "known_vehicle_ids",
                 "contains own_vehicle_id " + std::to_string(id) +
                     "; allowed: ids other than own_vehicle_id");
    }
  }
  lim.lane_count = static_cast<int>(
      r.integer_or(l, lp, "lane_count", c.lane.count, 127, std::max(lim.lane_count, c.lane.count)));
  lim.max_abs_position_m = r.any_real_or(l, lp, "max_abs_position_m", lim.max_abs_position_m);
  lim.max_abs_speed_mps = r.any_real_or(l, lp, "max_abs_speed_mps", lim.max_abs_speed_mps);
  lim.max_abs_accel_mps2 = r.any_real_or(l, lp, "max_abs_accel_mps2", lim.max_abs_accel_mps2);
  lim.max_depth_range_m = r.any_real_or(l, lp, "max_depth_range_m", lim.max_depth_range_m);
  lim.max_age_us_neighbours =
      r.any_integer_or(l, lp, "max_age_us_neighbours", lim.max_age_us_neighbours);
  lim.max_age_us_command = r.any_integer_or(l, lp, "max_age_us_command", lim.max_age_us_command);
  lim.max_age_us_depth = r.any_integer_or(l, lp, "max_age_us_depth", lim.max_age_us_depth);
  lim.max_age_us_leader = r.any_integer_or(l, lp, "max_age_us_leader", lim.max_age_us_leader);
  lim.max_future_us = r.any_integer_or(l, lp, "max_future_us", lim.max_future_us);
  for (const char* k : limit_keys) {
    f.push_back({lp + "." + k, l, lp, k});
  }
  return l;
}

// telemetry.limits.max_rate_hz: per input channel rate limits, {neighbours: .., command: .., ...}.
void read_rate_limits(const Reader& r, const YAML::Node& l, telemetry::TelemetryConfig& v,
                      std::vector<Field>& f) {
  const std::string lp = "telemetry.limits";
  telemetry::InboundLimits& lim = v.limits;
  const std::string rp = lp + ".max_rate_hz";
  const YAML::Node rates =
      r.map(l, lp, "max_rate_hz", {"neighbours", "command", "depth", "leader"}, false);
  if (has(r.yaml().root(), "sim")) {
    // A simulator runs faster than real time: limits in messages per wall-clock second would
    // drop its scripted traffic. Off unless the file sets them.
    lim.max_rate_hz.fill(0.0);
  }
  for (std::size_t i = 0; i < telemetry::kInputCount; ++i) {
    const std::string name = telemetry::to_string(static_cast<telemetry::Input>(i));
    lim.max_rate_hz[i] = r.any_real_or(rates, rp, name, lim.max_rate_hz[i]);
    f.push_back({rp + "." + name, rates, rp, name});
  }
}

// telemetry.auth (docs/authentication.md).
void read_auth(const Reader& r, const YAML::Node& t, telemetry::TelemetryConfig& v,
               std::vector<Field>& f) {
  const std::string p = "telemetry";
  const long max_id = std::numeric_limits<std::int32_t>::max();
  const std::string ap = p + ".auth";
  const std::initializer_list<const char*> auth_keys = {
      "enabled",        "key_file",           "sender_ids",
      "require_leader", "require_neighbours", "accept_unauthenticated_stop"};
  const YAML::Node a = r.map(t, p, "auth", auth_keys, false);
  telemetry::AuthConfig& au = v.auth;
  au.enabled = r.flag_or(a, ap, "enabled", au.enabled);
  au.key_file = r.string_or(a, ap, "key_file", false, au.key_file);
  std::vector<int> senders(au.sender_ids.begin(), au.sender_ids.end());
  senders = r.integers_or(a, ap, "sender_ids", 0, max_id, senders);
  au.sender_ids.assign(senders.begin(), senders.end());
  au.require_leader = r.flag_or(a, ap, "require_leader", au.require_leader);
  au.require_neighbours = r.flag_or(a, ap, "require_neighbours", au.require_neighbours);
  au.accept_unauthenticated_stop =
      r.flag_or(a, ap, "accept_unauthenticated_stop", au.accept_unauthenticated_stop);
  for (const char* k : auth_keys) {
    f.push_back({ap + "." + k, a, ap, k});
  }
}

}  // namespace

void read_telemetry(const Reader& r, DaemonConfig& c) {
  const std::string p = "telemetry";
  const YAML::Node t = r.map(r.yaml().root(), "", p,
                             {"url", "outputs", "inputs", "limits", "handle_batch", "auth"}, false);
  telemetry::TelemetryConfig& v = c.telemetry;
  v.url = r.string_or(t, p, "url", false, v.url);
  v.handle_batch = static_cast<int>(r.integer_or(t, p, "handle_batch", 1, 100000, v.handle_batch));
  std::vector<Field> f = {{"telemetry.url", t, p, "url"}};

  read_channels(r, t, v, f);
  const YAML::Node l = read_limits(r, t, c, v, f);
  read_rate_limits(r, l, v, f);
  read_auth(r, t, v, f);
  f.push_back({"telemetry.handle_batch", t, p, "handle_batch"});
  check_message(r, telemetry::validate(v), f, t.IsDefined() ? t : r.yaml().root(), p);
}

void read_runtime_and_storage(const Reader& r, DaemonConfig& c) {
  const std::string p = "runtime";
  const YAML::Node rt = r.map(
      r.yaml().root(), "", p,
      {"realtime_policy", "lock_memory", "stack_prefault_bytes", "fifo_priority", "cpu_affinity",
       "health_rate_hz", "watchdog_margin", "log_level", "tick_sync", "tick_margin_s"},
      false);
  RealtimeRequest& q = c.runtime.realtime;
  q.policy = r.choice_or(rt, p, "realtime_policy", {"enforce", "warn"}, "warn") == "enforce"
                 ? RealtimePolicy::kEnforce
                 : RealtimePolicy::kWarn;
  q.lock_memory = r.flag_or(rt, p, "lock_memory", q.lock_memory);
  q.stack_prefault_bytes =
      static_cast<std::size_t>(r.integer_or(rt, p, "stack_prefault_bytes", 0, 64L * 1024 * 1024,
                                            static_cast<long>(q.stack_prefault_bytes)));
  // 0 leaves the scheduler alone; 1..99 is SCHED_FIFO's range on Linux (sched(7)).
  q.fifo_priority = static_cast<int>(r.integer_or(rt, p, "fifo_priority", 0, 99, q.fifo_priority));
  q.cpu_affinity = r.integers_or(rt, p, "cpu_affinity", 0, 1023, q.cpu_affinity);
  {
    std::set<int> seen;
    for (const int cpu : q.cpu_affinity) {
      if (!seen.insert(cpu).second) {
        r.fail_key(rt, p, "cpu_affinity",
                   "lists CPU " + std::to_string(cpu) + " twice; allowed: distinct CPUs [0, 1023]");
      }
    }
  }
  const std::string level =
      r.choice_or(rt, p, "log_level", {"error", "warning", "notice", "info", "debug"}, "info");
  parse_log_priority(level, &c.runtime.log_level);
  const double loop_hz = 1.0 / c.control.sample_time_s;
  c.runtime.health_rate_hz =
      r.real_or(rt, p, "health_rate_hz", 0.01, loop_hz, c.runtime.health_rate_hz);
  c.runtime.watchdog_margin =
      r.real_or(rt, p, "watchdog_margin", 0.05, 0.9, c.runtime.watchdog_margin);

  const YAML::Node st = r.map(r.yaml().root(), "", "storage",
                              {"gains_path", "output_gains_path", "windows_dir"}, true);
  c.storage.gains_path = r.string(st, "storage", "gains_path", false);
  std::string dflt = c.storage.gains_path;
  const std::size_t dot = dflt.rfind('.');
  const std::size_t slash = dflt.rfind('/');
  if (dot != std::string::npos && dot > 0 && (slash == std::string::npos || dot > slash + 1)) {
    dflt.insert(dot, "-output");
  } else {
    dflt += "-output";
  }
  c.storage.output_gains_path = r.string_or(st, "storage", "output_gains_path", false, dflt);
  if (c.storage.output_gains_path == c.storage.gains_path) {
    r.fail_key(st, "storage", "output_gains_path",
               "must differ from gains_path (the two feedback modes keep separate gains)");
  }
  c.storage.windows_dir = r.string_or(st, "storage", "windows_dir", false, "");
}

void read_tick_sync(const Reader& r, DaemonConfig& c) {
  const std::string p = "runtime";
  const YAML::Node rt = r.yaml().root()[p];
  // Algorithm 2 on the estimator's states and Algorithm 4's output history (z of eq. (25))
  // assume ticks t_s apart; the raw window keeps every tick's real time.
  const char* uniform = uniform_ticks_required_by(c);
  const char* dflt = c.sim || uniform != nullptr ? "grid" : "fix";
  const bool fix = r.choice_or(rt, p, "tick_sync", {"grid", "fix"}, dflt) == "fix";
  if (fix && uniform != nullptr) {
    r.fail_key(rt, p, "tick_sync",
               std::string("fix needs state feedback learning from raw windows, not ") + uniform +
                   ", which assumes ticks t_s apart; allowed here: grid");
  }
  c.runtime.tick_sync = fix ? RuntimeConfig::TickSync::kFix : RuntimeConfig::TickSync::kGrid;
  c.runtime.tick_margin_s = r.real_or(rt, p, "tick_margin_s", 0.0, 0.05, c.runtime.tick_margin_s);
}

}  // namespace adpilot::runtime::config
