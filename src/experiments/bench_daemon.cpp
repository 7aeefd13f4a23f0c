// The daemon benchmark (bench_daemon.hpp): the bench bridge, the hog threads, the per-tick probes.
#include "adpilot/experiments/bench_daemon.hpp"

#include <sys/mman.h>
#include <time.h>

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
#include <string>
#include <thread>
#include <vector>

#include "adpilot/alloc/counter.hpp"
#include "adpilot/hal/linux/pty.hpp"
#include "adpilot/hal/linux/serial_port.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon.hpp"
#include "adpilot/sim/marvelmind_encoder.hpp"

namespace adpilot::experiments {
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
  bool serial_waits() const override { return true; }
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
        // Counted before the write: the daemon may parse the frame before write_all returns,
        // and what it parsed must never exceed what is counted as written (the counts compared
        // by the benchmark's test raced when the count came after the write).
        const std::uint64_t seq = positions_written_.load(std::memory_order_relaxed);
        position_written_ns_[seq % kWriteRing].store(now, std::memory_order_relaxed);
        positions_written_.store(seq + 1, std::memory_order_release);
        pty_.write_all(frame.data(), n);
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
        imu_written_.fetch_add(1, std::memory_order_release);  // before the write (see above)
        pty_.write_all(frame.data(), n);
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
  std::array<std::atomic<std::int64_t>, kWriteRing> position_written_ns_{};
  std::atomic<std::uint64_t> positions_written_{0};
  std::atomic<std::uint64_t> imu_written_{0};
  std::atomic<bool> writer_stop_{false};
  std::thread writer_;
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

// One thread per core spinning until the object is destroyed (none when `on` is false).
class CpuHog {
 public:
  explicit CpuHog(bool on) {
    if (!on) {
      return;
    }
    const unsigned n = std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 0; i < n; ++i) {
      threads_.emplace_back([this] {
        volatile std::uint64_t spin = 0;
        while (!stop_.load(std::memory_order_relaxed)) {
          spin = spin + 1;
        }
      });
    }
  }
  ~CpuHog() {
    stop_.store(true);
    for (std::thread& t : threads_) {
      t.join();
    }
  }
  CpuHog(const CpuHog&) = delete;
  CpuHog& operator=(const CpuHog&) = delete;

 private:
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

// What the daemon's tick observers measure (on the loop thread): the tick's compute time and
// heap allocations, and the age of the position data at the PCA9685 write.
class TickProbe {
 public:
  TickProbe(BenchBridge& bridge, BenchCaseResult& res) : bridge_(bridge), res_(res) {}

  void begin() {
    if (!started_) {
      started_ = true;
      bridge_.set_recording(true);
    }
    alloc_begin_ = alloc::thread_allocations();
    alloc::set_thread_counting(true);
    begin_ns_ = mono_ns();
  }

  void end(const runtime::Daemon& d) {
    const std::int64_t end_ns = mono_ns();
    alloc::set_thread_counting(false);
    const std::uint64_t a = alloc::thread_allocations() - alloc_begin_;
    res_.allocations += a;
    res_.max_allocations = std::max(res_.max_allocations, a);
    res_.ticks_allocating += a > 0 ? 1 : 0;
    compute_.record(end_ns - begin_ns_);
    const runtime::Daemon::TickProfile& profile = d.tick_profile();
    for (std::size_t s = 0; s < stages_.size(); ++s) {
      stages_[s].record(profile.ns[s]);
    }
    res_.positions_at_last_tick = bridge_.positions_written();
    res_.imu_at_last_tick = bridge_.imu_written();
    // What the daemon had parsed by then (a fix-synchronous loop reads on in its wait for the
    // next fix, after the last tick).
    res_.fixes = d.counters().fixes;
    res_.imu = d.counters().imu_samples;
    const control::ControllerOutput& o = d.controller().output();
    if (o.learning_event) {
      ++res_.learning_ticks;
      learn_compute_.record(end_ns - begin_ns_);
    }
    const std::int64_t write_ns = bridge_.last_data_write_ns();
    if (!o.pose.fix_stale && write_ns >= begin_ns_) {
      // Daemon's view: fix age at the tick's time + tick start → PCA9685 write.
      age_.record(o.pose.fix_age_us * 1000 + (write_ns - begin_ns_));
      const std::int64_t written = bridge_.position_written_ns(d.counters().fixes);
      if (written > 0) {
        age_true_.record(write_ns - written);  // frame written to the pty → PCA9685 write
        if (d.fix_sync() != nullptr && d.fix_sync()->placed()) {
          age_placed_.record(write_ns - written);
        } else if (d.fix_sync() != nullptr) {
          ++res_.ticks_unplaced;
        }
      }
    }
  }

  // The run's figures into the result, after run() returned.
  void finish(const runtime::Daemon& daemon) {
    res_.ticks = daemon.counters().ticks;
    res_.compute = stats_of(compute_);
    res_.jitter = stats_of(bridge_.lateness());
    res_.fix_age = stats_of(age_);
    res_.fix_age_true = stats_of(age_true_);
    res_.fix_age_placed = stats_of(age_placed_);
    res_.learning_compute = stats_of(learn_compute_);
    for (std::size_t s = 0; s < stages_.size(); ++s) {
      res_.stages[s] = stats_of(stages_[s]);
    }
    const runtime::LoopHealth h = daemon.timer().health();
    res_.overruns = h.overruns;
    res_.missed = h.missed_deadlines;
    res_.fault_activations = daemon.counters().fault_activations;
    res_.positions_written = bridge_.positions_written();
    res_.imu_written = bridge_.imu_written();
    res_.pty_dropped = bridge_.pty_counters().bytes_dropped;
  }

 private:
  BenchBridge& bridge_;
  BenchCaseResult& res_;
  DurationHistogram compute_, age_, age_true_, age_placed_, learn_compute_;
  std::array<DurationHistogram, runtime::Daemon::TickProfile::kStages> stages_{};
  bool started_ = false;
  std::int64_t begin_ns_ = 0;
  std::uint64_t alloc_begin_ = 0;
};

// The loop thread: real-time set-up (SCHED_FIFO cases), the bridge, the daemon until `stop`.
void run_loop(const runtime::DaemonConfig& config, const BenchCase& c, bool verbose,
              const std::atomic<bool>& stop, const std::atomic<bool>& recording_off,
              BenchCaseResult& res, std::string& learn_line, std::mutex& log_mutex) {
  if (c.fifo) {
    runtime::PosixRealtimeSyscalls sys;
    const runtime::RealtimeReport rep = runtime::apply_realtime_setup(bench_fifo_request(), sys);
    res.realtime_ok = rep.all_ok();
    res.realtime_report = rep.to_string();
  }
  BenchBridge bridge(config, &recording_off);
  runtime::Daemon daemon(config, bridge, nullptr, nullptr);
  TickProbe probe(bridge, res);
  daemon.set_tick_begin_observer([&](const runtime::Daemon&) { probe.begin(); });
  daemon.set_tick_observer([&](const runtime::Daemon& d) { probe.end(d); });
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
  probe.finish(daemon);
  if (c.fifo) {
    munlockall();
  }
}

}  // namespace

BenchStats stats_of(const DurationHistogram& h) {
  const runtime::DurationSummary s = runtime::summarize(h);
  return {s.p50_ns, s.p99_ns, s.max_ns, s.samples};
}

runtime::DaemonConfig bench_config(runtime::DaemonConfig base) {
  base.sim.reset();
  base.schedule.clear();
  base.safety.on_fault = runtime::SafetyConfig::OnFault::kHold;
  base.safety.engage_on_start = true;
  base.control.learn = true;
  return base;
}

runtime::RealtimeRequest bench_fifo_request() {
  runtime::RealtimeRequest r;
  r.policy = runtime::RealtimePolicy::kWarn;
  r.lock_memory = true;
  r.stack_prefault_bytes = 256 * 1024;
  r.fifo_priority = 80;
  return r;
}

bool probe_sched_fifo(runtime::RealtimeReport* report) {
  runtime::RealtimeReport probe;
  std::thread([&probe] {
    runtime::PosixRealtimeSyscalls sys;
    probe = runtime::apply_realtime_setup(bench_fifo_request(), sys);
    munlockall();
  }).join();
  bool ok = false;
  for (const auto& s : probe.steps) {
    if (s.step == "SCHED_FIFO") {
      ok = s.ok;
    }
  }
  if (report != nullptr) {
    *report = probe;
  }
  return ok;
}

std::vector<BenchCase> bench_cases(bool fifo) {
  std::vector<BenchCase> cases;
  for (const bool f : {false, true}) {
    if (f && !fifo) {
      continue;
    }
    for (const double rate : {12.0, 100.0}) {
      for (const bool sync : {false, true}) {
        for (const bool hog : {false, true}) {
          if (!sync || rate < kPositionRateHz) {
            cases.push_back({rate, hog, f, sync});
          }
        }
      }
    }
  }
  return cases;
}

BenchCaseResult run_bench_case(const runtime::DaemonConfig& base, const BenchCase& c,
                               double seconds, const std::string& gains_path, bool verbose) {
  runtime::DaemonConfig config = base;
  config.control.sample_time_s = 1.0 / c.rate_hz;
  config.vehicle.sample_time_s = config.control.sample_time_s;
  config.storage.gains_path = gains_path;
  config.runtime.tick_sync =
      c.fix_sync ? runtime::RuntimeConfig::TickSync::kFix : runtime::RuntimeConfig::TickSync::kGrid;
  std::remove(gains_path.c_str());  // every case starts unlearned, so it learns once

  BenchCaseResult res;
  res.c = c;
  res.period_s = config.control.sample_time_s;
  std::string learn_line;
  {
    const CpuHog hog(c.hog);
    std::atomic<bool> stop{false};
    std::atomic<bool> recording_off{false};
    std::mutex log_mutex;
    std::thread loop(
        [&] { run_loop(config, c, verbose, stop, recording_off, res, learn_line, log_mutex); });
    sleep_until_mono_ns(mono_ns() + static_cast<std::int64_t>(seconds * 1e9));
    recording_off.store(true);  // the exit's neutral ticks are not part of the loop
    stop.store(true);
    loop.join();
  }
  res.learn_message = learn_line;
  res.rss_kb = status_kb("VmRSS");
  res.hwm_kb = status_kb("VmHWM");
  return res;
}

}  // namespace adpilot::experiments
