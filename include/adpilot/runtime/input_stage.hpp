// The daemon's input stage: everything the loop reads in one tick, behind one call,
// `InputStage::read(now_ns, Inputs&)` (ros2_control's read(), libfranka's RobotControl state).
//
//   serial bytes ─ Marvelmind parser (docs/marvelmind.md) ─ device-clock maps ─┐
//   LCM inbound (commands first, then neighbours, depth, leader) ──────────────┼─▶ Inputs
//   joystick ─────────────────────────────────────────────────────────────────┘
//
// The stage owns the parser, the two device-clock maps, the per-sender neighbour tracks and the
// newest depth and leader messages; the bridge only supplies the devices. `Inputs` is what the
// controller sees this tick (its ControllerInput, minus the shell's own faults and the learning
// helper's result) plus the position fixes and IMU samples decoded since the last read, in
// arrival order, on the host's monotonic clock. Nothing in the stage writes an output or knows
// whether it runs on the car, in the simulator or in a test. RT-safe after construction: every
// buffer is sized once.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "adpilot/control/controller.hpp"
#include "adpilot/drivers/marvelmind.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/device_clock.hpp"
#include "adpilot/safety/neighbour_tracks.hpp"
#include "adpilot/telemetry/messages.hpp"

namespace adpilot::telemetry {
class Telemetry;
}

namespace adpilot::runtime {

// One decoded Marvelmind sample for the estimator: a position fix (0x0001 / 0x0011) or a gyro
// sample (0x0003), its time already mapped onto the host's monotonic clock.
struct InputSample {
  enum class Kind : std::uint8_t { kFix, kImu };
  Kind kind = Kind::kFix;
  estimation::PositionFix fix;      // kFix
  std::int64_t fix_latency_us = 0;  // kFix: measurement to frame, the device's latency field
  estimation::ImuSample imu;        // kImu
};

// At most kMaxSerialReadsPerTick reads of kSerialReadBytes each per tick, and no frame the stage
// delivers is shorter than the 23 bytes of a 0x0001 position frame (5 header + N = 16 payload + 2
// CRC, docs/marvelmind.md §1.2, §2.2 and §2.10): the sample buffer can never overflow.
// InputStage::await_fix reads at most kMaxAwaitReads more.
constexpr int kMaxSerialReadsPerTick = 16;
constexpr int kMaxAwaitReads = 8;
constexpr std::size_t kSerialReadBytes = 512;
constexpr std::size_t kMinDeliveredFrameBytes = 23;
constexpr std::size_t kMaxSamplesPerTick =
    (kMaxSerialReadsPerTick + kMaxAwaitReads) * kSerialReadBytes / kMinDeliveredFrameBytes + 1;

struct Inputs {
  // Filled by read(): times, operator input, neighbours, command age, depth, leader. The shell
  // adds its faults, dt_s, the learning helper's result and, when the run has one, the
  // StateReference's lateral state.
  control::ControllerInput controller;
  std::int64_t wall_us = 0;  // the host's wall clock now (inbound freshness is judged on it)
  std::array<InputSample, kMaxSamplesPerTick> samples{};
  std::size_t sample_count = 0;
  // samples[0, early_count) already went to an EarlySink while await_fix waited: the tick feeds
  // the estimator from early_count on.
  std::size_t early_count = 0;
  control::JoystickInput joystick;  // controller.op.joystick points here when one is connected
};

// Takes the samples await_fix decodes before the chunk that holds the awaited fix, while it
// still waits: the daemon runs the estimator on them then, so that the tick after the fix has only
// the fix to apply. RT-safe implementations only.
class EarlySink {
 public:
  virtual void feed(const InputSample& sample) noexcept = 0;

 protected:
  EarlySink() = default;
  ~EarlySink() = default;
  EarlySink(const EarlySink&) = default;
  EarlySink& operator=(const EarlySink&) = default;
};

// What await_fix found, and when the tick's work starts: when the chunk with the awaited fix was
// in hand (its parse counts as the tick's), else at the deadline.
struct AwaitResult {
  bool fix = false;
  std::int64_t work_start_ns = 0;
};

struct ReadStatus {
  bool serial_down = false;  // the Marvelmind port reported disconnected / error / end of stream
};

struct InputCounters {
  std::uint64_t serial_bytes = 0;
  std::uint64_t serial_errors = 0;  // reads returning kDisconnected / kError / kEndOfStream
  std::uint64_t fixes = 0, imu_samples = 0;
  std::uint64_t neighbour_messages = 0, commands = 0, depth_messages = 0, leader_messages = 0;
};

class InputStage {
 public:
  // `telemetry` may be null (no LCM inputs); it and the bridge must outlive the stage.
  InputStage(const DaemonConfig& config, Bridge& bridge, telemetry::Telemetry* telemetry);
  InputStage(const InputStage&) = delete;
  InputStage& operator=(const InputStage&) = delete;

  // Everything that arrived since the last call, at host monotonic time `now_ns`. `in` is
  // overwritten (its sample list starts empty, or with what await_fix decoded). RT-safe.
  ReadStatus read(std::int64_t now_ns, Inputs& in) noexcept;

  // The fix-synchronous tick on a bridge whose serial port waits (Bridge::serial_waits): reads
  // the port, each chunk stamped with the clock's time when it came, until a position frame
  // measured after `after_us` (host µs) is decoded or until deadline_ns (at most kMaxAwaitReads
  // reads that return data). The samples stay in `in` for the read() that follows; those of the
  // chunks before the one with the awaited fix also go to `early` (when not null) as they come,
  // and in.early_count counts them. When the fix came, the read() that follows does not read the
  // port again (what arrived since is the next tick's). RT-safe (the port's poll).
  AwaitResult await_fix(std::int64_t after_us, std::int64_t deadline_ns, Inputs& in,
                        EarlySink* early = nullptr) noexcept;

  const InputCounters& counters() const noexcept { return counters_; }
  const drivers::marvelmind::ParserCounters& parser_counters() const noexcept {
    return parser_.counters();
  }

 private:
  class Collector;  // parser sink → Inputs::samples
  void read_serial(std::int64_t now_us, Inputs& in) noexcept;
  bool feed_chunk(const hal::ReadResult& r, std::int64_t now_us, Inputs& in) noexcept;
  bool awaited_ = false;      // await_fix left samples for the next read()
  bool awaited_fix_ = false;  // … and the awaited fix among them
  void drain_inbound(Inputs& in) noexcept;
  void merge_neighbours(const adpilot::neighbours_t& m) noexcept;

  Bridge& bridge_;
  telemetry::Telemetry* telemetry_;
  std::int32_t leader_id_;
  drivers::marvelmind::Parser parser_;
  DeviceClockMap position_time_, imu_time_;  // device clock → host monotonic µs
  std::array<std::uint8_t, kSerialReadBytes> serial_buffer_{};
  bool serial_down_ = false;
  safety::NeighbourTracks neighbour_tracks_;  // per sender and vehicle id
  safety::NeighbourTable neighbours_;         // built from the tracks on every read
  std::array<adpilot::neighbours_t, 8> neighbour_batch_{};
  std::array<adpilot::operator_command_t, 8> command_batch_{};
  std::array<adpilot::depth_t, 8> depth_batch_{};
  adpilot::depth_t depth_{};
  bool depth_valid_ = false;
  std::array<adpilot::leader_t, 8> leader_batch_{};
  adpilot::leader_t leader_{};  // newest from platoon.leader_id
  bool leader_valid_ = false;
  std::int64_t last_command_us_ = 0;
  InputCounters counters_;
};

}  // namespace adpilot::runtime
