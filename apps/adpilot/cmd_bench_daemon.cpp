// adpilot bench-daemon: the daemon benchmark of experiments/bench_daemon.hpp (the unchanged
// daemon loop in real time against a bench bridge), its arguments and its table or JSON.
// A benchmark, never a test: the numbers depend on the machine and its load.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/experiments/bench_daemon.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/realtime.hpp"

namespace adpilot::cli {
namespace {

using experiments::BenchCase;
using experiments::BenchCaseResult;
using Stats = experiments::BenchStats;

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line)) {
    if (line.compare(0, 10, "model name") == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? line : line.substr(colon + 2);
    }
  }
  return "unknown CPU";
}

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

std::string fmt_us(std::int64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, ns < 10'000'000 ? "%.1f" : "%.0f", ns / 1e3);
  return buf;
}

std::string triple(const Stats& s) {
  if (s.n == 0) {
    return "n/a";
  }
  return fmt_us(s.p50) + " / " + fmt_us(s.p99) + " / " + fmt_us(s.max);
}

std::string stats_json(const Stats& s) {
  json::Object o;
  o.num("p50_us", s.p50 / 1e3).num("p99_us", s.p99 / 1e3).num("max_us", s.max / 1e3);
  o.num("samples", static_cast<double>(s.n));
  return o.done();
}

std::string case_name(const BenchCase& c) {
  std::ostringstream o;
  o << c.rate_hz << " Hz" << (c.fix_sync ? " fix-sync" : "") << ", "
    << (c.fifo ? "SCHED_FIFO 80" : "SCHED_OTHER") << (c.hog ? ", CPU hog" : "");
  return o.str();
}

// What the printed results say about the run as a whole.
struct BenchContext {
  std::string machine, load_before, load_after;
  double seconds = 0.0;
  bool fifo_ok = false;
  std::string probe;
};

// The results as one JSON object.
void print_json(const std::vector<BenchCaseResult>& results, const BenchContext& ctx) {
  std::string arr = "[";
  for (std::size_t i = 0; i < results.size(); ++i) {
    const BenchCaseResult& r = results[i];
    json::Object o;
    o.num("rate_hz", r.c.rate_hz).boolean("cpu_hog", r.c.hog);
    o.str("tick_sync", r.c.fix_sync ? "fix" : "grid");
    o.str("policy", r.c.fifo ? "SCHED_FIFO" : "SCHED_OTHER");
    o.num("seconds", r.seconds).num("period_s", r.period_s);
    o.num("ticks", static_cast<double>(r.ticks));
    o.raw("compute", stats_json(r.compute)).raw("jitter", stats_json(r.jitter));
    o.raw("fix_age_at_pca_write", stats_json(r.fix_age));
    o.raw("frame_written_to_pca_write", stats_json(r.fix_age_true));
    if (r.c.fix_sync) {
      o.raw("frame_written_to_pca_write_placed", stats_json(r.fix_age_placed));
      o.num("ticks_not_placed", static_cast<double>(r.ticks_unplaced));
    }
    o.num("overruns", static_cast<double>(r.overruns));
    o.num("missed_deadlines", static_cast<double>(r.missed));
    o.num("allocations", static_cast<double>(r.allocations));
    o.num("allocations_per_tick",
          r.ticks > 0 ? static_cast<double>(r.allocations) / static_cast<double>(r.ticks) : 0.0);
    o.num("ticks_allocating", static_cast<double>(r.ticks_allocating));
    o.num("max_allocations_in_a_tick", static_cast<double>(r.max_allocations));
    o.num("learning_ticks", static_cast<double>(r.learning_ticks));
    o.raw("learning_tick_compute", stats_json(r.learning_compute));
    json::Object stages;
    for (int s = 0; s < runtime::Daemon::TickProfile::kStages; ++s) {
      stages.raw(runtime::Daemon::TickProfile::stage_name(s),
                 stats_json(r.stages[static_cast<std::size_t>(s)]));
    }
    o.raw("compute_by_stage", stages.done());
    o.str("learning_log", r.learn_message);
    o.num("fixes", static_cast<double>(r.fixes)).num("imu_samples", static_cast<double>(r.imu));
    o.num("position_frames_written", static_cast<double>(r.positions_written));
    o.num("imu_frames_written", static_cast<double>(r.imu_written));
    o.num("position_frames_written_by_last_tick", static_cast<double>(r.positions_at_last_tick));
    o.num("imu_frames_written_by_last_tick", static_cast<double>(r.imu_at_last_tick));
    o.num("pty_bytes_dropped", static_cast<double>(r.pty_dropped));
    o.num("fault_activations", static_cast<double>(r.fault_activations));
    o.num("vm_rss_kb", static_cast<double>(r.rss_kb))
        .num("vm_hwm_kb", static_cast<double>(r.hwm_kb));
    o.num("exit_code", r.exit_code).str("reason", r.reason);
    if (r.c.fifo) {
      o.str("realtime_setup", r.realtime_report);
    }
    arr += (i ? "," : "") + o.done();
  }
  arr += "]";
  json::Object top;
  top.str("machine", ctx.machine)
      .str("loadavg_before", ctx.load_before)
      .str("loadavg_after", ctx.load_after);
  top.num("seconds_per_case", ctx.seconds).boolean("sched_fifo_permitted", ctx.fifo_ok);
  top.str("realtime_probe", ctx.probe);
  top.raw("cases", arr);
  std::cout << top.done() << "\n";
}

// The results as a markdown table, with what each column measures.
void print_table(const std::vector<BenchCaseResult>& results, const BenchContext& ctx) {
  std::cout << "machine: " << ctx.machine << "; load average " << ctx.load_before << " before, "
            << ctx.load_after << " after; " << ctx.seconds << " s per configuration\n"
            << "real-time set-up (policy warn):\n"
            << ctx.probe << "\n"
            << "| configuration | ticks | compute p50 / p99 / max [us] | jitter p50 / p99 / "
               "max [us] | fix age at PCA write p50 / p99 / max [ms] | overruns | allocs / "
               "tick | learning tick [us] | VmRSS / VmHWM [MB] |\n"
            << "|---|---|---|---|---|---|---|---|---|\n";
  for (const BenchCaseResult& r : results) {
    const auto ms = [](const Stats& s) {
      if (s.n == 0) {
        return std::string("n/a");
      }
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.1f / %.1f / %.1f", s.p50 / 1e6, s.p99 / 1e6, s.max / 1e6);
      return std::string(buf);
    };
    char mem[48];
    std::snprintf(mem, sizeof mem, "%.1f / %.1f", r.rss_kb / 1024.0, r.hwm_kb / 1024.0);
    char allocs[32];
    std::snprintf(allocs, sizeof allocs, "%.2f",
                  r.ticks > 0 ? static_cast<double>(r.allocations) / r.ticks : 0.0);
    std::cout << "| " << case_name(r.c) << " | " << r.ticks << " | " << triple(r.compute) << " | "
              << triple(r.jitter) << " | " << ms(r.fix_age)
              << " (frame written: " << ms(r.fix_age_true)
              << (r.c.fix_sync ? "; placed ticks: " + ms(r.fix_age_placed) + ", " +
                                     std::to_string(r.ticks_unplaced) + " not placed"
                               : std::string())
              << ") | " << r.overruns << " | " << allocs << " | "
              << (r.learning_compute.n > 0 ? fmt_us(r.learning_compute.max) : "none") << " | "
              << mem << " |\n";
  }
  std::cout
      << "\ncompute: tick start to end of its work (serial read + parse, estimate, decide,\n"
         "control and learning, PCA9685 write, fill telemetry; fix-sync: from the read that\n"
         "returned the awaited fix, the gyro samples before it already filtered in the wait);\n"
         "jitter: wake-up lateness of\n"
         "every loop sleep; fix age: the daemon's age of the newest fix at the tick plus tick\n"
         "start to PCA9685 write (in brackets: from the frame's write into the pty to the\n"
         "PCA9685 write; fix-sync: the same over the ticks the sync placed, and how many ticks\n"
         "it did not place: start-up until it locks onto the stream); memory: the whole process "
         "after each configuration (VmHWM is the\n"
         "process peak so far, and mlockall under SCHED_FIFO locks the hog threads' stacks\n"
         "too)\n";
  std::cout << "\ncompute by stage, p50 / p99 / max [us] (read: serial and LCM input; estimate: "
               "samples into the\npose filter, the tick's other inputs; control: "
               "Controller::tick; write: PCA9685 write;\npublish: event log and telemetry "
               "frames)\n| configuration |";
  for (int s = 0; s < runtime::Daemon::TickProfile::kStages; ++s) {
    std::cout << " " << runtime::Daemon::TickProfile::stage_name(s) << " |";
  }
  std::cout << "\n|---|---|---|---|---|---|\n";
  for (const BenchCaseResult& r : results) {
    std::cout << "| " << case_name(r.c) << " |";
    for (const Stats& s : r.stages) {
      std::cout << " " << triple(s) << " |";
    }
    std::cout << "\n";
  }
  for (const BenchCaseResult& r : results) {
    if (!r.learn_message.empty()) {
      std::cout << case_name(r.c) << ": " << r.learn_message << "\n";
    }
  }
}

int run_bench_daemon(const std::vector<std::string>& args) {
  ArgParser p("adpilot bench-daemon",
              "[--config FILE] [--seconds S] [--quick] [--no-fifo] [--json] [--verbose]",
              "Runs the unchanged daemon loop in real time against a bench bridge (real\n"
              "CLOCK_MONOTONIC, a pty fed with Marvelmind frames at wall-clock times, the mock\n"
              "PCA9685) at 12 Hz and 100 Hz, without and with a CPU hog (one spinning thread per\n"
              "core), under SCHED_OTHER and, when permitted, SCHED_FIFO. Prints tick compute\n"
              "time, wake-up jitter and the age of the position data at the PCA9685 write as\n"
              "p50 / p99 / max, heap allocations per tick on the loop thread, and resident\n"
              "memory. A benchmark, not a test: the numbers depend on the machine and its load.");
  p.add_option("--config", "FILE", "daemon configuration to start from (default config/sim.yaml)");
  p.add_option("--seconds", "S",
               "wall-clock seconds per configuration (default 13: the 12 Hz learning tick comes "
               "after ~11 s)");
  p.add_flag("--no-fifo", "skip the SCHED_FIFO configurations even if permitted");
  p.add_flag("--quick",
             "smoke run: 12 Hz on the grid and fix-synchronous only, without the hog, 3 s each "
             "unless --seconds (no learning tick: not a measurement)");
  p.add_flag("--json", "print one JSON object");
  p.add_flag("--verbose", "print the daemon's event log to stderr");
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  const bool quick = p.has("--quick");
  const double seconds = p.value("--seconds") ? parse_double("--seconds", *p.value("--seconds"))
                                              : (quick ? 3.0 : 13.0);
  if (!(seconds >= 0.2 && seconds <= 3600.0)) {
    throw UsageError("--seconds must be in [0.2, 3600]");
  }
  const std::string config_path = p.value("--config") ? *p.value("--config") : "config/sim.yaml";
  const runtime::DaemonConfig base =
      experiments::bench_config(runtime::load_daemon_config(config_path));
  for (const double rate : {12.0, 100.0}) {
    const std::string err = adp::validate(base.control.exploration, 1.0 / rate);
    if (!err.empty()) {
      std::cerr << "adpilot bench-daemon: exploration invalid at " << rate << " Hz: " << err
                << "\n";
      return 1;
    }
  }
  char dir_template[] = "/tmp/adpilot-bench-XXXXXX";
  const char* dir = mkdtemp(dir_template);
  if (dir == nullptr) {
    std::cerr << "adpilot bench-daemon: cannot create a temporary directory\n";
    return 1;
  }
  const std::string gains_path = std::string(dir) + "/gains.txt";

  // Can this process do the real-time set-up? Probed on a throw-away thread (policy warn).
  runtime::RealtimeReport probe;
  const bool fifo_ok = experiments::probe_sched_fifo(&probe);
  const std::string load_before = loadavg();

  std::vector<BenchCaseResult> results;
  std::vector<BenchCase> cases = experiments::bench_cases(fifo_ok && !p.has("--no-fifo"));
  if (quick) {
    const auto drop = [](const BenchCase& c) { return c.hog || c.rate_hz != 12.0; };
    cases.erase(std::remove_if(cases.begin(), cases.end(), drop), cases.end());
  }
  for (const BenchCase& c : cases) {
    if (!p.has("--json")) {
      std::cerr << "running " << case_name(c) << " for " << seconds << " s...\n";
    }
    results.push_back(
        experiments::run_bench_case(base, c, seconds, gains_path, p.has("--verbose")));
  }
  std::remove(gains_path.c_str());
  std::remove((gains_path + ".tmp").c_str());
  rmdir(dir);
  const std::string load_after = loadavg();
  const std::string machine =
      cpu_model() + ", " + std::to_string(std::thread::hardware_concurrency()) + " cores";

  const BenchContext ctx{machine, load_before, load_after, seconds, fifo_ok, probe.to_string()};
  if (p.has("--json")) {
    print_json(results, ctx);
  } else {
    print_table(results, ctx);
  }
  bool ok = true;
  for (const BenchCaseResult& r : results) {
    ok = ok && r.exit_code == 0;
  }
  return ok ? 0 : 1;
}

const Registration kRegistration{"bench-daemon",
                                 "benchmark the daemon loop in real time (compute, jitter, age)",
                                 &run_bench_daemon};

}  // namespace
}  // namespace adpilot::cli
