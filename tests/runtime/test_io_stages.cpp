// The daemon's I/O seam: InputStage::read and OutputStage::write against a scripted byte stream,
// the register model of the PCA9685 and the datasheet's formulas (docs/pca9685.md §7.3.3,
// §7.3.5; docs/marvelmind.md §2.2, §2.5).
#include <catch2/catch.hpp>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <vector>

#include "../support/files.hpp"
#include "adpilot/alloc/counter.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"
#include "adpilot/math/constants.hpp"
#include "adpilot/runtime/input_stage.hpp"
#include "adpilot/runtime/output_stage.hpp"
#include "adpilot/sim/marvelmind_encoder.hpp"

using namespace adpilot;
using Catch::Matchers::WithinAbs;

namespace {

// A clock whose sleep jumps to the deadline and moves the register model's clock with it.
class SteppedClock final : public runtime::MonotonicClock {
 public:
  explicit SteppedClock(hal::mock::MockPca9685& chip) : chip_(chip) {
    chip_.set_time_us(now_ / 1000);
  }
  std::int64_t now_ns() const override { return now_; }
  void sleep_until_ns(std::int64_t deadline_ns) override {
    now_ = std::max(now_, deadline_ns);
    chip_.set_time_us(now_ / 1000);
  }

 private:
  hal::mock::MockPca9685& chip_;
  std::int64_t now_ = 5'000'000'000;
};

// Returns the scripted chunks one read at a time, then kTimeout (nothing more arrived).
class ScriptedStream final : public hal::ByteStream {
 public:
  struct Chunk {
    hal::ReadStatus status = hal::ReadStatus::kData;
    std::vector<std::uint8_t> bytes;
  };
  std::deque<Chunk> chunks;
  hal::ReadResult read(std::uint8_t* data, std::size_t capacity, int) noexcept override {
    hal::ReadResult r;
    if (chunks.empty()) {
      return r;  // kTimeout
    }
    Chunk& c = chunks.front();
    r.status = c.status;
    if (c.status == hal::ReadStatus::kData) {
      r.bytes = std::min(capacity, c.bytes.size());
      std::memcpy(data, c.bytes.data(), r.bytes);
      c.bytes.erase(c.bytes.begin(), c.bytes.begin() + static_cast<std::ptrdiff_t>(r.bytes));
      if (!c.bytes.empty()) {
        return r;
      }
    }
    chunks.pop_front();
    return r;
  }
};

class TestBridge final : public runtime::Bridge {
 public:
  TestBridge() : clock_(chip) {}
  runtime::MonotonicClock& clock() override { return clock_; }
  std::int64_t epoch_us(std::int64_t monotonic_ns) const override {
    return 1'700'000'000'000'000 + monotonic_ns / 1000;
  }
  hal::ByteStream& serial() override { return stream; }
  hal::I2cBus& i2c() override { return chip; }
  const hal::JoystickState* poll_joystick() override { return joystick_connected ? &js : nullptr; }

  hal::mock::MockPca9685 chip;
  ScriptedStream stream;
  hal::JoystickState js;
  bool joystick_connected = false;

 private:
  SteppedClock clock_;
};

std::vector<std::uint8_t> position_mm_frame(std::uint32_t t_ms, std::int32_t x_mm,
                                            std::int32_t y_mm, std::uint16_t latency_ms = 0) {
  sim::marvelmind::PositionMm p;
  p.timestamp_ms = t_ms;
  p.x_mm = x_mm;
  p.y_mm = y_mm;
  p.latency_ms = latency_ms;
  std::vector<std::uint8_t> f(sim::marvelmind::kPositionMmFrameSize);
  REQUIRE(sim::marvelmind::encode_position_mm(p, f.data(), f.size()) == f.size());
  return f;
}

std::vector<std::uint8_t> imu_raw_frame(std::uint32_t t_ms, std::int16_t gyro_z_lsb) {
  sim::marvelmind::ImuRaw imu;
  imu.timestamp_ms = t_ms;
  imu.gyro_lsb = {0, 0, gyro_z_lsb};
  std::vector<std::uint8_t> f(sim::marvelmind::kImuRawFrameSize);
  REQUIRE(sim::marvelmind::encode_imu_raw(imu, f.data(), f.size()) == f.size());
  return f;
}

void append(std::vector<std::uint8_t>& to, const std::vector<std::uint8_t>& bytes) {
  to.insert(to.end(), bytes.begin(), bytes.end());
}

// The datasheet's chain for a pulse the chip emits (§7.3.5 prescale, §7.3.3 whole counts), then
// the servo calibration's two linear halves (actuation/actuator.hpp), written out here.
double emitted_steering_rad(const runtime::DaemonConfig& c, double requested_pulse_us) {
  const double f_osc = c.pwm.chip.oscillator_hz;
  const double prescale = std::round(f_osc / (4096.0 * c.pwm.chip.frequency_hz)) - 1.0;
  const double count_us = 1e6 * (prescale + 1.0) / f_osc;
  const double pulse = std::round(requested_pulse_us / count_us) * count_us;
  const actuation::SteeringConfig& s = c.pwm.actuation.steering;
  const double d = pulse - s.centre_pulse_us;
  const double edge = d >= 0.0 ? s.pulse_at_120_deg_us : s.pulse_at_60_deg_us;
  const double steering_deg = 30.0 * d / (edge - s.centre_pulse_us) * (d >= 0.0 ? 1.0 : -1.0);
  return steering_deg * math::kPi / 180.0;
}

// The shipped car configuration (config/adpilot.yaml): its channels, chip and calibration.
runtime::DaemonConfig car_config() {
  return runtime::load_daemon_config(test::config_dir() + "/adpilot.yaml");
}

}  // namespace

TEST_CASE(
    "the output stage writes both pulses in one block and reports the steering the chip emits",
    "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  runtime::OutputStage out(c, bridge.chip);
  std::string reason;
  REQUIRE(out.bring_up(bridge.clock(), 2'000'000, &reason));
  REQUIRE(out.ready());
  // Neutral first (both channels), before anything else is written.
  REQUIRE_THAT(bridge.chip.pulse_us(c.devices.steering_channel),
               WithinAbs(c.pwm.actuation.steering.centre_pulse_us, 2.5));
  REQUIRE_THAT(bridge.chip.pulse_us(c.devices.throttle_channel),
               WithinAbs(c.pwm.actuation.esc.neutral_pulse_us, 2.5));

  for (const double steering_pulse : {1600.3, 1391.7, 1500.0}) {
    bridge.chip.clear_log();
    actuation::ActuatorOutput cmd;
    cmd.steering_pulse_us = steering_pulse;
    cmd.throttle_pulse_us = 1561.0;
    const runtime::WriteStatus w = out.write(cmd);
    REQUIRE(w.ok);
    REQUIRE_THAT(w.applied_steering_rad, WithinAbs(emitted_steering_rad(c, steering_pulse), 1e-12));
    // Adjacent channels: one transfer from LED<first>_ON_L with both channels' 8 bytes.
    REQUIRE(bridge.chip.log().size() == 1);
    const int first = std::min(c.devices.steering_channel, c.devices.throttle_channel);
    REQUIRE(bridge.chip.log()[0].start_register == 0x06 + 4 * first);
    REQUIRE(bridge.chip.log()[0].size == 8);
    // What the register model emits is the pulse the status was computed from.
    const double f_osc = c.pwm.chip.oscillator_hz;
    const double count_us = 1e6 * (std::round(f_osc / (4096.0 * c.pwm.chip.frequency_hz))) / f_osc;
    REQUIRE_THAT(bridge.chip.pulse_us(c.devices.steering_channel),
                 WithinAbs(std::round(steering_pulse / count_us) * count_us, 1e-9));
  }
  REQUIRE(out.counters().pwm_writes == 4);  // neutral at bring-up + 3
  REQUIRE(out.counters().pwm_write_failures == 0);
  REQUIRE_FALSE(out.faulted());
}

TEST_CASE(
    "the output stage reports failed writes, and i2c_failure_limit of them in a row is the fault",
    "[runtime][io]") {
  runtime::DaemonConfig c = car_config();
  c.pwm.chip.max_consecutive_failures = 10;  // the I2C fault comes from the stage's own count
  TestBridge bridge;
  runtime::OutputStage out(c, bridge.chip);
  REQUIRE(out.bring_up(bridge.clock(), 2'000'000, nullptr));
  actuation::ActuatorOutput cmd;
  cmd.steering_pulse_us = 1550.0;
  cmd.throttle_pulse_us = 1500.0;
  bridge.chip.fail_all(EREMOTEIO);
  for (int i = 1; i <= c.safety.i2c_failure_limit; ++i) {
    REQUIRE_FALSE(out.faulted());
    const runtime::WriteStatus w = out.write(cmd);
    REQUIRE_FALSE(w.ok);
    REQUIRE(w.applied_steering_rad == 0.0);
  }
  REQUIRE(out.faulted());
  REQUIRE(out.counters().pwm_write_failures ==
          static_cast<std::uint64_t>(c.safety.i2c_failure_limit));
  bridge.chip.clear_faults();
  REQUIRE(out.write(cmd).ok);  // one good write clears the streak
  REQUIRE_FALSE(out.faulted());
}

TEST_CASE("a chip that never answers fails the bring-up with the reason", "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  bridge.chip.fail_all(EREMOTEIO);
  runtime::OutputStage out(c, bridge.chip);
  std::string reason;
  REQUIRE_FALSE(out.bring_up(bridge.clock(), 50'000, &reason));
  REQUIRE(reason.find("PCA9685 did not come up within 50 ms") != std::string::npos);
  REQUIRE(reason.find("last errno " + std::to_string(EREMOTEIO)) != std::string::npos);
  REQUIRE_FALSE(out.write(actuation::ActuatorOutput{}).ok);
}

TEST_CASE("the input stage returns the fixes and gyro samples of a tick in arrival order",
          "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  runtime::InputStage stage(c, bridge, nullptr);
  runtime::Inputs in;
  // One chunk: fix, gyro, fix (device times 1000, 1010, 1062 ms), the first fix 12 ms late.
  ScriptedStream::Chunk chunk;
  append(chunk.bytes, position_mm_frame(1000, 1234, -567, 12));
  append(chunk.bytes, imu_raw_frame(1010, 100));
  append(chunk.bytes, position_mm_frame(1062, 1240, -560));
  bridge.stream.chunks.push_back(chunk);
  const std::int64_t now_ns = bridge.clock().now_ns();
  const runtime::ReadStatus r = stage.read(now_ns, in);
  REQUIRE_FALSE(r.serial_down);
  REQUIRE(in.sample_count == 3);
  REQUIRE(in.samples[0].kind == runtime::InputSample::Kind::kFix);
  REQUIRE(in.samples[1].kind == runtime::InputSample::Kind::kImu);
  REQUIRE(in.samples[2].kind == runtime::InputSample::Kind::kFix);
  REQUIRE_THAT(in.samples[0].fix.x_m, WithinAbs(1.234, 1e-12));
  REQUIRE_THAT(in.samples[0].fix.y_m, WithinAbs(-0.567, 1e-12));
  REQUIRE(in.samples[0].fix.valid);
  // The first fix anchors the device clock: its time is its receive time less its latency
  // (docs/marvelmind.md §2.3); the later one lies between it and now, never in the future.
  REQUIRE(in.samples[0].fix.utime_us == now_ns / 1000 - 12'000);
  REQUIRE(in.samples[2].fix.utime_us > in.samples[0].fix.utime_us);
  REQUIRE(in.samples[2].fix.utime_us <= now_ns / 1000);
  // 100 LSB of 0.0175 °/s (§2.5).
  REQUIRE_THAT(in.samples[1].imu.yaw_rate_radps,
               WithinAbs(100 * 0.0175 * math::kPi / 180.0, 1e-12));
  REQUIRE(in.controller.now_us == now_ns / 1000);
  REQUIRE(in.controller.now_epoch_us == bridge.epoch_us(now_ns));
  REQUIRE(in.controller.neighbours != nullptr);
  REQUIRE(in.controller.op.joystick == nullptr);
  REQUIRE(stage.counters().fixes == 2);
  REQUIRE(stage.counters().imu_samples == 1);
  REQUIRE(stage.counters().serial_bytes == chunk.bytes.size());

  // The next read starts with an empty sample list.
  REQUIRE_FALSE(stage.read(now_ns + 10'000'000, in).serial_down);
  REQUIRE(in.sample_count == 0);
}

TEST_CASE("the input stage reports a lost serial link until bytes arrive again", "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  runtime::InputStage stage(c, bridge, nullptr);
  runtime::Inputs in;
  // Half a frame, then the port goes away: the half frame must not join the next bytes.
  const std::vector<std::uint8_t> f = position_mm_frame(2000, 100, 200);
  ScriptedStream::Chunk half;
  half.bytes.assign(f.begin(), f.begin() + 10);
  bridge.stream.chunks.push_back(half);
  ScriptedStream::Chunk gone;
  gone.status = hal::ReadStatus::kDisconnected;
  bridge.stream.chunks.push_back(gone);
  std::int64_t t = bridge.clock().now_ns();
  REQUIRE_FALSE(stage.read(t, in).serial_down);  // the half frame; the read stops at a short chunk
  REQUIRE(stage.read(t += 83'000'000, in).serial_down);
  REQUIRE(stage.read(t += 83'000'000, in).serial_down);  // still down: nothing was read
  REQUIRE(stage.counters().serial_errors == 1);          // one outage, counted once
  ScriptedStream::Chunk back;
  back.bytes.assign(f.begin() + 10, f.end());  // the rest of the old frame: garbage now
  append(back.bytes, position_mm_frame(2100, 300, 400));
  bridge.stream.chunks.push_back(back);
  REQUIRE_FALSE(stage.read(t += 83'000'000, in).serial_down);
  REQUIRE(in.sample_count == 1);
  REQUIRE_THAT(in.samples[0].fix.x_m, WithinAbs(0.300, 1e-12));
}

TEST_CASE("one read decodes at most what its bounded reads hold, and never overflows its buffer",
          "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  runtime::InputStage stage(c, bridge, nullptr);
  runtime::Inputs in;
  // The shortest delivered frame, 0x0001 (23 bytes, §2.2), back to back: far more than a tick's
  // kMaxSerialReadsPerTick reads of kSerialReadBytes.
  std::uint8_t payload[16] = {};
  std::uint8_t frame[64];
  const std::size_t size =
      sim::marvelmind::encode_frame(0x0001, payload, sizeof payload, frame, sizeof frame);
  REQUIRE(size == runtime::kMinDeliveredFrameBytes);
  ScriptedStream::Chunk flood;
  for (int i = 0; i < 2000; ++i) {
    flood.bytes.insert(flood.bytes.end(), frame, frame + size);
  }
  bridge.stream.chunks.push_back(flood);
  stage.read(bridge.clock().now_ns(), in);
  const std::size_t bytes_read = runtime::kMaxSerialReadsPerTick * runtime::kSerialReadBytes;
  REQUIRE(stage.counters().serial_bytes == bytes_read);
  REQUIRE(in.sample_count == bytes_read / size);  // every complete frame, none lost
  REQUIRE(in.sample_count <= runtime::kMaxSamplesPerTick);
}

TEST_CASE("the input stage hands the joystick to the controller as a plain input",
          "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TestBridge bridge;
  runtime::InputStage stage(c, bridge, nullptr);
  runtime::Inputs in;
  bridge.joystick_connected = true;
  bridge.js.connected = true;
  bridge.js.manual_active = true;
  bridge.js.steering = -0.25;
  bridge.js.throttle = 0.5;
  bridge.js.engage_presses = 3;
  bridge.js.change_left_presses = 2;
  stage.read(bridge.clock().now_ns(), in);
  REQUIRE(in.controller.op.joystick == &in.joystick);
  REQUIRE(in.joystick.manual_active);
  REQUIRE(in.joystick.steering == -0.25);
  REQUIRE(in.joystick.throttle == 0.5);
  REQUIRE(in.joystick.engage_presses == 3);
  REQUIRE(in.joystick.change_left_presses == 2);
  bridge.joystick_connected = false;
  stage.read(bridge.clock().now_ns(), in);
  REQUIRE(in.controller.op.joystick == nullptr);
}

namespace {

// A port whose bytes arrive at scripted times: a read with a timeout moves the clock to the next
// arrival within it (or by the whole timeout), as poll(2) on the car's port does.
class TimedBridge final : public runtime::Bridge {
 public:
  struct Arrival {
    std::int64_t at_ns = 0;
    std::vector<std::uint8_t> bytes;
  };
  class Clock final : public runtime::MonotonicClock {
   public:
    std::int64_t now_ns() const override { return now; }
    void sleep_until_ns(std::int64_t deadline_ns) override { now = std::max(now, deadline_ns); }
    std::int64_t now = 7'000'000'000;
  };
  class Stream final : public hal::ByteStream {
   public:
    explicit Stream(TimedBridge& b) : b_(b) {}
    hal::ReadResult read(std::uint8_t* data, std::size_t capacity,
                         int timeout_ms) noexcept override {
      hal::ReadResult r;
      if (b_.arrivals.empty()) {
        b_.clock_.now += std::int64_t{timeout_ms} * 1'000'000;
        return r;
      }
      Arrival& a = b_.arrivals.front();
      if (a.at_ns > b_.clock_.now + std::int64_t{timeout_ms} * 1'000'000) {
        b_.clock_.now += std::int64_t{timeout_ms} * 1'000'000;
        return r;  // kTimeout
      }
      b_.clock_.now = std::max(b_.clock_.now, a.at_ns);
      r.status = hal::ReadStatus::kData;
      r.bytes = std::min(capacity, a.bytes.size());
      std::memcpy(data, a.bytes.data(), r.bytes);
      b_.arrivals.pop_front();
      return r;
    }

   private:
    TimedBridge& b_;
  };
  runtime::MonotonicClock& clock() override { return clock_; }
  std::int64_t epoch_us(std::int64_t monotonic_ns) const override { return monotonic_ns / 1000; }
  hal::ByteStream& serial() override { return stream_; }
  bool serial_waits() const override { return true; }
  hal::I2cBus& i2c() override { return chip_; }

  std::deque<Arrival> arrivals;
  Clock clock_;

 private:
  Stream stream_{*this};
  hal::mock::MockPca9685 chip_;
};

// Records what await_fix hands over early, and the clock's time when it did (no allocation).
class RecordingSink final : public runtime::EarlySink {
 public:
  explicit RecordingSink(const TimedBridge& bridge) : bridge_(bridge) {}
  void feed(const runtime::InputSample& sample) noexcept override {
    if (count < samples.size()) {
      samples[count] = sample;
      fed_at_ns[count] = bridge_.clock_.now;
    }
    ++count;
  }
  std::array<runtime::InputSample, 8> samples{};
  std::array<std::int64_t, 8> fed_at_ns{};
  std::size_t count = 0;

 private:
  const TimedBridge& bridge_;
};

}  // namespace

TEST_CASE(
    "await_fix reads until the awaited fix arrives, stamped with its arrival, and the next "
    "read keeps it",
    "[runtime][io]") {
  const runtime::DaemonConfig c = car_config();
  TimedBridge bridge;
  runtime::InputStage stage(c, bridge, nullptr);
  runtime::Inputs in;
  const std::int64_t t0 = bridge.clock_.now;
  // Left unread since the last tick: an older fix and a gyro sample; then a gyro sample at
  // +1.5 ms and the awaited fix at +3 ms (device 62 ms after the older one).
  std::vector<std::uint8_t> old_bytes = position_mm_frame(1000, 100, 200);
  append(old_bytes, imu_raw_frame(1005, 10));
  bridge.arrivals.push_back({t0, old_bytes});
  bridge.arrivals.push_back({t0 + 1'500'000, imu_raw_frame(1060, 20)});
  bridge.arrivals.push_back({t0 + 3'000'000, position_mm_frame(1062, 110, 210)});
  RecordingSink early(bridge);
  std::size_t allocations = 0;
  runtime::AwaitResult got;
  {
    const adpilot::alloc::AllocationCounter counter;
    got = stage.await_fix(t0 / 1000 + 1, t0 + 5'000'000, in, &early);
    allocations = counter.count();
    REQUIRE(got.fix);
  }
  CHECK(allocations == 0);  // it runs on the loop thread, between the sleep and the tick
  CHECK(bridge.clock_.now == t0 + 3'000'000);  // it returned when the fix came
  CHECK(got.work_start_ns == t0 + 3'000'000);  // the tick's work starts with the fix's chunk
  REQUIRE(in.sample_count == 4);
  CHECK(in.samples[0].fix.utime_us == t0 / 1000);  // the older fix, anchoring the device clock
  REQUIRE(in.samples[3].kind == runtime::InputSample::Kind::kFix);
  // Its receive time is its arrival: the device clock's map takes it as the smaller latency.
  CHECK(in.samples[3].fix.utime_us == (t0 + 3'000'000) / 1000);
  CHECK(in.samples[3].fix_latency_us == 0);
  // The chunks before the fix's went to the sink as they came, in order; the fix did not.
  REQUIRE(early.count == 3);
  CHECK(in.early_count == 3);
  CHECK(early.samples[0].kind == runtime::InputSample::Kind::kFix);
  CHECK(early.samples[0].fix.utime_us == in.samples[0].fix.utime_us);
  CHECK(early.fed_at_ns[1] == t0);
  CHECK(early.samples[2].kind == runtime::InputSample::Kind::kImu);
  CHECK(early.samples[2].imu.utime_us == in.samples[2].imu.utime_us);
  CHECK(early.fed_at_ns[2] == t0 + 1'500'000);
  // The read after a found fix keeps the samples and leaves the port to the next tick.
  bridge.arrivals.push_back({bridge.clock_.now, imu_raw_frame(1065, 40)});
  REQUIRE_FALSE(stage.read(bridge.clock_.now, in).serial_down);
  CHECK(in.sample_count == 4);  // the awaited samples reach the tick's estimator
  CHECK(in.early_count == 3);   // … from the fix on
  CHECK(stage.counters().fixes == 2);
  CHECK(bridge.arrivals.size() == 1);
  REQUIRE_FALSE(stage.read(bridge.clock_.now, in).serial_down);
  CHECK(in.sample_count == 1);  // the next tick reads it
  CHECK(in.early_count == 0);
  CHECK(bridge.arrivals.empty());

  // No fix before the deadline: no fix at the deadline, what came is kept for the read (and went
  // to the sink), the work starts at the deadline.
  const std::int64_t t1 = bridge.clock_.now;
  bridge.arrivals.push_back({t1 + 1'000'000, imu_raw_frame(1070, 30)});
  early.count = 0;
  got = stage.await_fix(t1 / 1000, t1 + 4'000'000, in, &early);
  CHECK_FALSE(got.fix);
  CHECK(bridge.clock_.now >= t1 + 4'000'000);
  CHECK(bridge.clock_.now <= t1 + 5'000'000);  // timeouts are whole milliseconds
  CHECK(got.work_start_ns == bridge.clock_.now);
  CHECK(early.count == 1);
  REQUIRE_FALSE(stage.read(bridge.clock_.now, in).serial_down);
  CHECK(in.sample_count == 1);
  CHECK(in.early_count == 1);
  CHECK(in.samples[0].kind == runtime::InputSample::Kind::kImu);
}
