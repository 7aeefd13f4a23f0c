// adpilot bench-daemon: real-time benchmark of the unchanged daemon loop. A
// BenchBridge gives the Daemon the real CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME), a real
// pseudo-terminal read through the real SerialPort and fed at wall-clock times by a writer thread
// with Marvelmind frames (position 16 Hz, raw IMU 100 Hz) of a car driving straight at 0.3 m/s
// with a 2 cm weave (so the learner's data has rank), and the mock PCA9685 as the bus. Measured
// per configuration (12 / 100 Hz, with / without a CPU hog, SCHED_OTHER / SCHED_FIFO when
// permitted): tick compute time, wake-up jitter, the age of the position data at the PCA9685
// write, heap allocations per tick on the loop thread, and resident memory.
// A benchmark, never a test: the numbers depend on the machine and its load.
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <new>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/alloc/counter.hpp"
#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/hal/linux/pty.hpp"
#include "adpilot/hal/linux/serial_port.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"
#include "adpilot/json.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/loop_timer.hpp"
#include "adpilot/runtime/realtime.hpp"
#include "adpilot/sim/marvelmind_encoder.hpp"

namespace adpilot::cli {
namespace {

namespace mm = sim::marvelmind;
using runtime::DurationHistogram;

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void sleep_until_mono_ns(std::int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

// The car the writer thread reports: straight along +X at 0.3 m/s, with a 2 cm, 0.25 Hz weave
// about the lane-0 centre line (Y = 0), so that x1..x4 vary and the learner's rank condition can
// hold. It is not steered by the daemon's outputs (open loop): only timing is benchmarked.
constexpr double kSpeedMps = 0.3;
constexpr double kWeaveM = 0.02;
constexpr double kWeaveRadS = 2.0 * adpilot::math::kPi * 0.25;
constexpr double kPositionRateHz = 16.0;
constexpr double kImuRateHz = 100.0;
constexpr std::uint8_t kHedgehog = 1;
constexpr std::size_t kWriteRing = 4096;  // position frames remembered by write time

// The bench's bridge: real clock (recording each loop sleep's lateness), a real pty + SerialPort
// fed by a writer thread at wall-clock times, and the mock PCA9685 with the real time as its
// clock (the 500 µs oscillator rule) and the time of the latest data write remembered.
class BenchBridge final : public runtime::Bridge {
 public:
  // Lateness is recorded while set_recording(true) and `recording_off` (optional, set by another
  // thread) is false.
  BenchBridge(const runtime::DaemonConfig& config, const std::atomic<bool>* recording_off)
      : pca_(config.pwm.chip.oscillator_hz) {
    clock_.off = recording_off;
    pca_.set_logging(false);  // the transaction log would allocate
    hal::linux_::SerialPortConfig sc;
    sc.device_path = pty_.slave_path();
    sc.baud = config.devices.serial_baud;
    serial_ = std::make_unique<hal::linux_::SerialPort>(sc);
    epoch_offset_us_ = [] {
      timespec r{};
      clock_gettime(CLOCK_REALTIME, &r);
      return static_cast<std::int64_t>(r.tv_sec) * 1'000'000 + r.tv_nsec / 1000 - mono_ns() / 1000;
    }();
    for (auto& w : position_written_ns_) {
      w.store(0, std::memory_order_relaxed);
    }
    writer_ = std::thread([this] { writer_main(); });
  }
  ~BenchBridge() override {
    writer_stop_.store(true);
    writer_.join();
  }
  BenchBridge(const BenchBridge&) = delete;
  BenchBridge& operator=(const BenchBridge&) = delete;

  runtime::MonotonicClock& clock() override { return clock_; }
  std::int64_t epoch_us(std::int64_t monotonic_ns) const override {
    return epoch_offset_us_ + monotonic_ns / 1000;
  }
  hal::ByteStream& serial() override { return *serial_; }
  hal::I2cBus& i2c() override { return bus_; }

  // Wake-up lateness of every sleep while recording is on (the LoopTimer's own histogram is
  // reset per health window, so it cannot give whole-run percentiles).
  void set_recording(bool on) { clock_.recording.store(on, std::memory_order_relaxed); }
  const DurationHistogram& lateness() const { return clock_.lateness; }
  // Monotonic time of the last PCA9685 data write (a transfer with register data).
  std::int64_t last_data_write_ns() const { return bus_.last_data_write_ns; }
  // When the writer wrote the `n`-th position frame (1-based) to the pty master; 0 if unknown.
  std::int64_t position_written_ns(std::uint64_t n) const {
    if (n == 0 || n > positions_written_.load(std::memory_order_acquire)) {
      return 0;
    }
    return position_written_ns_[(n - 1) % kWriteRing].load(std::memory_order_relaxed);
  }
  std::uint64_t positions_written() const { return positions_written_.load(); }
  std::uint64_t imu_written() const { return imu_written_.load(); }
  const hal::linux_::PtyCounters& pty_counters() const { return pty_.counters(); }

 private:
  class Clock final : public runtime::MonotonicClock {
   public:
    std::int64_t now_ns() const override { return real.now_ns(); }
    void sleep_until_ns(std::int64_t deadline_ns) override {
      real.sleep_until_ns(deadline_ns);
      if (recording.load(std::memory_order_relaxed) &&
          (off == nullptr || !off->load(std::memory_order_relaxed))) {
        lateness.record(real.now_ns() - deadline_ns);
      }
    }
    runtime::PosixMonotonicClock real;
    std::atomic<bool> recording{false};
    const std::atomic<bool>* off = nullptr;
    DurationHistogram lateness;
  };

  class Bus final : public hal::I2cBus {
   public:
    explicit Bus(hal::mock::MockPca9685& pca) : pca_(pca) {}
    hal::I2cStatus transfer(const std::uint8_t* send, std::size_t send_size, std::uint8_t* recv,
                            std::size_t recv_size) noexcept override {
      const std::int64_t now = mono_ns();
      pca_.set_time_us(now / 1000);
      const hal::I2cStatus s = pca_.transfer(send, send_size, recv, recv_size);
      if (send_size > 1) {
        last_data_write_ns = now;
      }
      return s;
    }
    std::int64_t last_data_write_ns = 0;

   private:
    hal::mock::MockPca9685& pca_;
  };

  void writer_main() {
    const std::int64_t t0 = mono_ns();
    const double pos_period_ns = 1e9 / kPositionRateHz;
    const double imu_period_ns = 1e9 / kImuRateHz;
    std::uint64_t kp = 1, ki = 1;
    std::array<std::uint8_t, 64> frame{};
    while (!writer_stop_.load(std::memory_order_relaxed)) {
      const auto tp = t0 + static_cast<std::int64_t>(std::llround(kp * pos_period_ns));
      const auto ti = t0 + static_cast<std::int64_t>(std::llround(ki * imu_period_ns));
      const std::int64_t next = std::min(tp, ti);
      sleep_until_mono_ns(next);
      const std::int64_t now = mono_ns();
      const double t_s = (next - t0) * 1e-9;
      const auto device_ms = static_cast<std::uint32_t>(next / 1'000'000);
      if (next == tp) {
        mm::PositionMm p;
        p.timestamp_ms = device_ms;
        p.x_mm = mm::metres_to_mm(kSpeedMps * t_s);
        p.y_mm = mm::metres_to_mm(kWeaveM * std::sin(kWeaveRadS * t_s));
        p.address = kHedgehog;
        const std::size_t n = mm::encode_position_mm(p, frame.data(), frame.size());
        const std::uint64_t seq = positions_written_.load(std::memory_order_relaxed);
        position_written_ns_[seq % kWriteRing].store(now, std::memory_order_relaxed);
        pty_.write_all(frame.data(), n);
        positions_written_.store(seq + 1, std::memory_order_release);
        ++kp;
      } else {
        // Heading ψ = atan(dY/dX) of the weave; the gyro reports its derivative.
        const double slope = kWeaveM * kWeaveRadS * std::cos(kWeaveRadS * t_s) / kSpeedMps;
        const double slope_rate =
            -kWeaveM * kWeaveRadS * kWeaveRadS * std::sin(kWeaveRadS * t_s) / kSpeedMps;
        const double yaw_rate = slope_rate / (1.0 + slope * slope);
        mm::ImuRaw imu;
        imu.accel_mg = {0, 0, 1000};
        imu.gyro_lsb = {0, 0, mm::radps_to_gyro_lsb(yaw_rate)};
        imu.address = kHedgehog;
        imu.timestamp_ms = device_ms;
        const std::size_t n = mm::encode_imu_raw(imu, frame.data(), frame.size());
        pty_.write_all(frame.data(), n);
        imu_written_.fetch_add(1, std::memory_order_relaxed);
        ++ki;
      }
    }
  }

  Clock clock_;
  hal::mock::MockPca9685 pca_;
  Bus bus_{pca_};
  hal::linux_::PseudoTerminal pty_;
  std::unique_ptr<hal::linux_::SerialPort> serial_;
  std::int64_t epoch_offset_us_ = 0;
  std::array<std::atomic<std::int64_t>, kWriteRing> position_written_ns_;
  std::atomic<std::uint64_t> positions_written_{0};
  std::atomic<std::uint64_t> imu_written_{0};
  std::atomic<bool> writer_stop_{false};
  std::thread writer_;
};

struct BenchCase {
  double rate_hz = 12.0;
  bool hog = false;
  bool fifo = false;
};

struct Stats {
  std::int64_t p50 = 0, p99 = 0, max = 0;
  std::uint64_t n = 0;
};

Stats stats_of(const DurationHistogram& h) {
  const runtime::DurationSummary s = runtime::summarize(h);
  return {s.p50_ns, s.p99_ns, s.max_ns, s.samples};
}

struct CaseResult {
  BenchCase c;
  double seconds = 0.0;
  double period_s = 0.0;
  std::uint64_t ticks = 0;
  Stats compute, jitter, fix_age, fix_age_true;
  std::uint64_t overruns = 0, missed = 0;
  std::uint64_t allocations = 0, ticks_allocating = 0, max_allocations = 0;
  std::uint64_t learning_ticks = 0;
  Stats learning_compute;
  std::uint64_t fixes = 0, imu = 0, positions_written = 0, imu_written = 0, pty_dropped = 0;
  // What the writer had written when the last tick ended (the daemon's counts are compared
  // with these: frames written later were never read).
  std::uint64_t positions_at_last_tick = 0, imu_at_last_tick = 0;
  std::uint64_t fault_activations = 0;
  std::string learn_message;
  bool realtime_ok = true;
  std::string realtime_report;
  long rss_kb = 0, hwm_kb = 0;
  int exit_code = 0;
  std::string reason;
};

long status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(f, line)) {
    if (line.compare(0, k.size(), k) == 0) {
      return std::atol(line.c_str() + k.size());
    }
  }
  return -1;
}

runtime::RealtimeRequest fifo_request() {
  runtime::RealtimeRequest r;
  r.policy = runtime::RealtimePolicy::kWarn;
  r.lock_memory = true;
  r.stack_prefault_bytes = 256 * 1024;
  r.fifo_priority = 80;
  return r;
}

// Runs one configuration: hog threads (if any), then the daemon on its own loop thread for
// `seconds` of wall-clock time.
CaseResult run_case(const runtime::DaemonConfig& base, const BenchCase& c, double seconds,
                    const std::string& gains_path, bool verbose) {
  runtime::DaemonConfig config = base;
  config.control.sample_time_s = 1.0 / c.rate_hz;
  config.vehicle.sample_time_s = config.control.sample_time_s;
  config.storage.gains_path = gains_path;
  std::remove(gains_path.c_str());  // every case starts unlearned, so it learns once

  CaseResult res;
  res.c = c;
  res.period_s = config.control.sample_time_s;

  std::atomic<bool> hog_stop{false};
  std::vector<std::thread> hogs;
  if (c.hog) {
    const unsigned n = std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 0; i < n; ++i) {
      hogs.emplace_back([&hog_stop] {
        volatile std::uint64_t spin = 0;
        while (!hog_stop.load(std::memory_order_relaxed)) {
          spin = spin + 1;
        }
      });
    }
  }

  std::atomic<bool> stop{false};
  std::atomic<bool> started{false};
  std::atomic<bool> recording_off{false};
  std::mutex log_mutex;
  std::string learn_line;
  std::thread loop([&] {
    if (c.fifo) {
      runtime::PosixRealtimeSyscalls sys;
      const runtime::RealtimeReport rep = runtime::apply_realtime_setup(fifo_request(), sys);
      res.realtime_ok = rep.all_ok();
      res.realtime_report = rep.to_string();
    }
    BenchBridge bridge(config, &recording_off);
    runtime::Daemon daemon(config, bridge, nullptr, nullptr);
    DurationHistogram compute, age, age_true, learn_compute;
    std::int64_t begin_ns = 0;
    std::uint64_t alloc_begin = 0;
    daemon.set_tick_begin_observer([&](const runtime::Daemon&) {
      if (!started.load(std::memory_order_relaxed)) {
        started.store(true);
        bridge.set_recording(true);
      }
      alloc_begin = alloc::thread_allocations();
      alloc::set_thread_counting(true);
      begin_ns = mono_ns();
    });
    daemon.set_tick_observer([&](const runtime::Daemon& d) {
      const std::int64_t end_ns = mono_ns();
      alloc::set_thread_counting(false);
      const std::uint64_t a = alloc::thread_allocations() - alloc_begin;
      res.allocations += a;
      res.max_allocations = std::max(res.max_allocations, a);
      res.ticks_allocating += a > 0 ? 1 : 0;
      compute.record(end_ns - begin_ns);
      res.positions_at_last_tick = bridge.positions_written();
      res.imu_at_last_tick = bridge.imu_written();
      const control::ControllerOutput& o = d.controller().output();
      if (o.learning_event) {
        ++res.learning_ticks;
        learn_compute.record(end_ns - begin_ns);
      }
      const std::int64_t write_ns = bridge.last_data_write_ns();
      if (!o.pose.fix_stale && write_ns >= begin_ns) {
        // Daemon's view: fix age at the tick's time + tick start → PCA9685 write.
        age.record(o.pose.fix_age_us * 1000 + (write_ns - begin_ns));
        const std::int64_t written = bridge.position_written_ns(d.counters().fixes);
        if (written > 0) {
          age_true.record(write_ns - written);  // frame written to the pty → PCA9685 write
        }
      }
    });
    runtime::DaemonOptions opt;
    opt.stop = &stop;
    opt.log = [&](const std::string& line) {
      if (verbose) {
        std::cerr << line << "\n";
      }
      if (line.find("learn") != std::string::npos) {
        std::lock_guard<std::mutex> lock(log_mutex);
        learn_line = line;
      }
    };
    const std::int64_t t_start = mono_ns();
    const runtime::DaemonResult r = daemon.run(opt);
    bridge.set_recording(false);
    res.seconds = (mono_ns() - t_start) * 1e-9;
    res.exit_code = r.exit_code;
    res.reason = r.reason;
    res.ticks = daemon.counters().ticks;
    res.compute = stats_of(compute);
    res.jitter = stats_of(bridge.lateness());
    res.fix_age = stats_of(age);
    res.fix_age_true = stats_of(age_true);
    res.learning_compute = stats_of(learn_compute);
    const runtime::LoopHealth h = daemon.timer().health();
    res.overruns = h.overruns;
    res.missed = h.missed_deadlines;
    res.fixes = daemon.counters().fixes;
    res.imu = daemon.counters().imu_samples;
    res.fault_activations = daemon.counters().fault_activations;
    res.positions_written = bridge.positions_written();
    res.imu_written = bridge.imu_written();
    res.pty_dropped = bridge.pty_counters().bytes_dropped;
    if (c.fifo) {
      munlockall();
    }
  });
  sleep_until_mono_ns(mono_ns() + static_cast<std::int64_t>(seconds * 1e9));
  recording_off.store(true);  // the exit's neutral ticks are not part of the loop
  stop.store(true);
  loop.join();
  hog_stop.store(true);
  for (std::thread& t : hogs) {
    t.join();
  }
  res.learn_message = learn_line;
  res.rss_kb = status_kb("VmRSS");
  res.hwm_kb = status_kb("VmHWM");
  return res;
}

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
  o << c.rate_hz << " Hz, " << (c.fifo ? "SCHED_FIFO 80" : "SCHED_OTHER")
    << (c.hog ? ", CPU hog" : "");
  return o.str();
}

int run_bench_daemon(const std::vector<std::string>& args) {
  ArgParser p("adpilot bench-daemon", "[--config FILE] [--seconds S] [--json] [--verbose]",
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
  p.add_flag("--json", "print one JSON object");
  p.add_flag("--verbose", "print the daemon's event log to stderr");
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  const double seconds =
      p.value("--seconds") ? parse_double("--seconds", *p.value("--seconds")) : 13.0;
  if (!(seconds >= 0.2 && seconds <= 3600.0)) {
    throw UsageError("--seconds must be in [0.2, 3600]");
  }
  const std::string config_path = p.value("--config") ? *p.value("--config") : "config/sim.yaml";
  runtime::DaemonConfig base = runtime::load_daemon_config(config_path);
  // The real daemon on a bench: no simulator section (learning from the estimator, as on the
  // car), no LCM (telemetry frames are still filled every tick, just not published), and a fault
  // holds neutral instead of ending the run.
  base.sim.reset();
  base.schedule.clear();
  base.safety.on_fault = runtime::SafetyConfig::OnFault::kHold;
  base.safety.engage_on_start = true;
  base.control.learn = true;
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

  // Can this process do the real-time set-up? Probe on a throw-away thread (policy warn).
  runtime::RealtimeReport probe;
  std::thread([&probe] {
    runtime::PosixRealtimeSyscalls sys;
    probe = runtime::apply_realtime_setup(fifo_request(), sys);
    munlockall();
  }).join();
  bool fifo_ok = false;
  for (const auto& s : probe.steps) {
    if (s.step == "SCHED_FIFO") {
      fifo_ok = s.ok;
    }
  }
  const std::string load_before = loadavg();

  std::vector<BenchCase> cases;
  for (const bool fifo : {false, true}) {
    if (fifo && (!fifo_ok || p.has("--no-fifo"))) {
      continue;
    }
    for (const double rate : {12.0, 100.0}) {
      for (const bool hog : {false, true}) {
        cases.push_back({rate, hog, fifo});
      }
    }
  }
  std::vector<CaseResult> results;
  for (const BenchCase& c : cases) {
    if (!p.has("--json")) {
      std::cerr << "running " << case_name(c) << " for " << seconds << " s...\n";
    }
    results.push_back(run_case(base, c, seconds, gains_path, p.has("--verbose")));
  }
  std::remove(gains_path.c_str());
  std::remove((gains_path + ".tmp").c_str());
  rmdir(dir);
  const std::string load_after = loadavg();
  const std::string machine =
      cpu_model() + ", " + std::to_string(std::thread::hardware_concurrency()) + " cores";

  if (p.has("--json")) {
    std::string arr = "[";
    for (std::size_t i = 0; i < results.size(); ++i) {
      const CaseResult& r = results[i];
      json::Object o;
      o.num("rate_hz", r.c.rate_hz).boolean("cpu_hog", r.c.hog);
      o.str("policy", r.c.fifo ? "SCHED_FIFO" : "SCHED_OTHER");
      o.num("seconds", r.seconds).num("period_s", r.period_s);
      o.num("ticks", static_cast<double>(r.ticks));
      o.raw("compute", stats_json(r.compute)).raw("jitter", stats_json(r.jitter));
      o.raw("fix_age_at_pca_write", stats_json(r.fix_age));
      o.raw("frame_written_to_pca_write", stats_json(r.fix_age_true));
      o.num("overruns", static_cast<double>(r.overruns));
      o.num("missed_deadlines", static_cast<double>(r.missed));
      o.num("allocations", static_cast<double>(r.allocations));
      o.num("allocations_per_tick",
            r.ticks > 0 ? static_cast<double>(r.allocations) / static_cast<double>(r.ticks) : 0.0);
      o.num("ticks_allocating", static_cast<double>(r.ticks_allocating));
      o.num("max_allocations_in_a_tick", static_cast<double>(r.max_allocations));
      o.num("learning_ticks", static_cast<double>(r.learning_ticks));
      o.raw("learning_tick_compute", stats_json(r.learning_compute));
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
    top.str("machine", machine).str("loadavg_before", load_before).str("loadavg_after", load_after);
    top.num("seconds_per_case", seconds).boolean("sched_fifo_permitted", fifo_ok);
    top.str("realtime_probe", probe.to_string());
    top.raw("cases", arr);
    std::cout << top.done() << "\n";
  } else {
    std::cout << "machine: " << machine << "; load average " << load_before << " before, "
              << load_after << " after; " << seconds << " s per configuration\n"
              << "real-time set-up (policy warn):\n"
              << probe.to_string() << "\n"
              << "| configuration | ticks | compute p50 / p99 / max [us] | jitter p50 / p99 / "
                 "max [us] | fix age at PCA write p50 / p99 / max [ms] | overruns | allocs / "
                 "tick | learning tick [us] | VmRSS / VmHWM [MB] |\n"
              << "|---|---|---|---|---|---|---|---|---|\n";
    for (const CaseResult& r : results) {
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
                << " (frame written: " << ms(r.fix_age_true) << ") | " << r.overruns << " | "
                << allocs << " | "
                << (r.learning_compute.n > 0 ? fmt_us(r.learning_compute.max) : "none") << " | "
                << mem << " |\n";
    }
    std::cout
        << "\ncompute: tick start to end of its work (serial read + parse, estimate, decide,\n"
           "control and learning, PCA9685 write, fill telemetry); jitter: wake-up lateness of\n"
           "every loop sleep; fix age: the daemon's age of the newest fix at the tick plus tick\n"
           "start to PCA9685 write (in brackets: from the frame's write into the pty to the\n"
           "PCA9685 write); memory: the whole process after each configuration (VmHWM is the\n"
           "process peak so far, and mlockall under SCHED_FIFO locks the hog threads' stacks\n"
           "too)\n";
    for (const CaseResult& r : results) {
      if (!r.learn_message.empty()) {
        std::cout << case_name(r.c) << ": " << r.learn_message << "\n";
      }
    }
  }
  bool ok = true;
  for (const CaseResult& r : results) {
    ok = ok && r.exit_code == 0;
  }
  return ok ? 0 : 1;
}

const Registration kRegistration{"bench-daemon",
                                 "benchmark the daemon loop in real time (compute, jitter, age)",
                                 &run_bench_daemon};

}  // namespace
}  // namespace adpilot::cli
