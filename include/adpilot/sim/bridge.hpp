// The simulator's bridge (bridge.hpp): `adpilotd --sim` runs the same daemon against it. Its
// clock is simulation time, and sleeping on it advances the simulated world to the deadline:
// physics substeps of the simulated car (sim::SimVehicle) steered and driven by the pulses the
// daemon latched into the mock PCA9685; real Marvelmind frames (position 0x0011, raw IMU 0x0003,
// optionally fused IMU 0x0005) written into a pseudo-terminal whose slave the daemon reads with
// the real SerialPort; scripted neighbour vehicles published on LCM. Before the sleep returns
// it waits (bounded) until the bytes and messages have been delivered, so a run is a
// deterministic function of the configuration and the seed, however fast it goes.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "adpilot/hal/linux/pty.hpp"
#include "adpilot/hal/linux/serial_port.hpp"
#include "adpilot/hal/mock/mock_pca9685.hpp"
#include "adpilot/math/random.hpp"
#include "adpilot/runtime/bridge.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/state_reference.hpp"
#include "adpilot/sim/effects.hpp"
#include "adpilot/sim/vehicle.hpp"

namespace adpilot::telemetry {
class Telemetry;
}

namespace lcm {
class LCM;
}

namespace adpilot::sim {

// How scripted neighbours are sent.
enum class NeighbourSender : std::uint8_t {
  kRoadside,  // one neighbours_t per period from a roadside unit listing every scripted car
  kV2V,       // one neighbours_t per car and period, sender = that car (count 1)
};

// Simulator settings that are not part of the configuration file.
struct SimBridgeOptions {
  // Simulated seconds per wall-clock second: 0 = as fast as possible, 1 = real time (to watch
  // with lcm-spy), 2 = twice as fast...
  double realtime_factor = 0.0;
  // Bound on each delivery wait (pty bytes, neighbour messages), wall-clock ms.
  int delivery_timeout_ms = 1000;
  bool fused_imu = false;  // also send 0x0005 at imu_rate_hz
  NeighbourSender neighbour_sender = NeighbourSender::kRoadside;
  std::int32_t roadside_id = 100;  // must be in telemetry.limits.known_roadside_ids
  // The simulated hedgehog's address; 0 = devices.hedgehog_address, or 1 when that is 0 (any).
  std::uint8_t hedgehog_address = 0;
  double hedgehog_height_m = 0.0;  // Z of the fixes
  // µs since the UNIX epoch at simulation time 0; 0 = CLOCK_REALTIME at construction.
  std::int64_t epoch_us = 0;
};

// Where a scripted neighbour is.
struct NeighbourState {
  std::int32_t vehicle_id = 0;
  int lane = 0;
  double position_m = 0.0;  // along-road s (front bumper)
  double speed_mps = 0.0;
};

struct SimCounters {
  std::uint64_t advances = 0;       // sleeps that advanced the world
  std::uint64_t physics_steps = 0;  // integration segments (substeps and event splits)
  std::uint64_t position_frames = 0, imu_frames = 0, fused_frames = 0;
  std::uint64_t position_dropouts = 0;  // fixes measured but lost (sim.position_dropout_*)
  std::uint64_t bytes_written = 0;
  std::uint64_t bytes_dropped = 0;
  std::uint64_t neighbour_messages = 0;  // published
  std::uint64_t depth_messages = 0;      // depth_t published (scenario obstacles)
  std::uint64_t leader_messages = 0;     // leader_t published (scenario platoon_leader_id)
  std::uint64_t serial_delivery_timeouts = 0;
  std::uint64_t neighbour_delivery_timeouts = 0;
  std::uint64_t serial_backlog = 0;   // advances whose bytes could not all fit the tty queue
  std::int64_t trigger_time_ns = -1;  // when the neighbour profiles' trigger fired (sim time)
};

// The `delivered` counter of SimBridge for a daemon reading its LCM inputs through `telemetry`:
// the neighbour, leader and depth messages its inbound side has handled (queued for the loop, or
// refused: rate limit, validation), so that a refused message is never waited for.
std::function<std::uint64_t()> inbound_handled(const telemetry::Telemetry& telemetry);

// The plant's part of the simulator's effects (servo lag, tyres), for SimVehicle. Throws
// std::invalid_argument naming the key when any effect (plant or sensor) is out of its range.
PlantEffects plant_effects(const runtime::SimEffects& effects);

class SimBridge final : public runtime::Bridge, public runtime::StateReference {
 public:
  // Simulation time starts at kStartNs (so no sample has time 0) with the car at rest in
  // lane.start_lane's centre + sim.initial_x1_m, heading sim.initial_heading_rad, at
  // X = lane.road_start_x_m, the ESC unarmed. `lcm` (optional, must outlive the bridge) carries
  // the scripted neighbours, the leader's V2V and the depth camera's readings on their
  // telemetry.inputs channels; `delivered` (optional, e.g. inbound_handled(telemetry)) returns
  // how many of those messages the daemon's inbound side has handled so far, and each sleep
  // waits (bounded) until it has caught up with what was published, so a run does not depend on
  // the machine's speed. Throws std::invalid_argument
  // when config.sim is missing or invalid (rates, steps, more than 8 neighbours, ids), and
  // std::runtime_error when the pty or the serial port cannot be set up.
  SimBridge(const runtime::DaemonConfig& config, lcm::LCM* lcm = nullptr,
            std::function<std::uint64_t()> delivered = {}, SimBridgeOptions options = {});
  ~SimBridge() override;
  SimBridge(const SimBridge&) = delete;
  SimBridge& operator=(const SimBridge&) = delete;

  static constexpr std::int64_t kStartNs = 1'000'000'000;

  // --- Bridge -------------------------------------------------------------------------------
  runtime::MonotonicClock& clock() override { return clock_; }
  std::int64_t epoch_us(std::int64_t monotonic_ns) const override;
  hal::ByteStream& serial() override { return waiting_serial_; }
  // A read with a timeout waits in simulated time (WaitingSerial), as the car's port does.
  bool serial_waits() const override { return true; }
  hal::I2cBus& i2c() override { return pca_; }
  // --- StateReference: the simulated car's true lateral state (sim.learning_state: truth) -----
  bool lateral_state(double centre_y_m, Eigen::Vector4d* x) const override {
    return true_lateral_state(centre_y_m, x);
  }
  // The simulated car's true lateral error state about the lane centre line at map
  // Y = centre_y_m (the estimator's kModelYLeft convention). Always true. RT-safe.
  bool true_lateral_state(double centre_y_m, Eigen::Vector4d* x) const;

  // Set by the sleep that reaches sim.duration_s of simulation time: the daemon's
  // DaemonOptions::finished, which ends the run after the tick that follows.
  const std::atomic<bool>& finished() const noexcept { return finished_; }

  // Advances the world to `deadline_ns` (what clock().sleep_until_ns does). No-op if not later
  // than now. No heap allocation except inside LCM's publish (scripted neighbours).
  void advance_to(std::int64_t deadline_ns);

  // --- for tests and the run summary ---------------------------------------------------------
  std::int64_t now_ns() const noexcept { return now_ns_; }
  double sim_time_s() const noexcept { return (now_ns_ - kStartNs) * 1e-9; }
  const sim::SimVehicle& vehicle() const noexcept { return vehicle_; }
  const sim::VehicleState& vehicle_state() const noexcept { return vehicle_.state(); }
  double true_speed_mps() const noexcept { return vehicle_.state().speed_mps; }
  // Ego's along-road s of the front bumper: X − road_start_x + vehicle_length/2 (the hedgehog
  // sits at the body's centre), as the gap checker expects.
  double ego_position_m() const noexcept;
  const std::vector<NeighbourState>& neighbours() const noexcept { return neighbour_states_; }
  // The simulated depth camera's last reading (centre / left / right distances, m).
  double depth_centre_m() const noexcept { return depth_.centre_m; }
  double depth_left_m() const noexcept { return depth_.left_m; }
  // Steering (rad, + = left) and speed command the car is currently given, decoded from the
  // latched pulses.
  double steering_rad() const noexcept { return steering_rad_; }
  double commanded_speed_mps() const noexcept { return commanded_speed_mps_; }
  bool esc_armed() const noexcept { return esc_armed_; }
  const SimCounters& counters() const noexcept { return counters_; }
  const hal::linux_::PtyCounters& pty_counters() const noexcept { return pty_.counters(); }
  const hal::linux_::PseudoTerminal& pty() const noexcept { return pty_; }
  hal::mock::MockPca9685& pca() noexcept { return pca_; }
  std::uint8_t hedgehog_address() const noexcept { return hedgehog_address_; }
  const SimBridgeOptions& options() const noexcept { return options_; }

 private:
  class SimClock final : public runtime::MonotonicClock {
   public:
    explicit SimClock(SimBridge& bridge) : bridge_(bridge) {}
    std::int64_t now_ns() const override { return bridge_.now_ns_; }
    void sleep_until_ns(std::int64_t deadline_ns) override { bridge_.advance_to(deadline_ns); }

   private:
    SimBridge& bridge_;
  };

  // The port the daemon reads: the real SerialPort on the pty. A read with a timeout first
  // advances the simulated world, event by event, until bytes are readable or the timeout has
  // passed — what a real port's poll does while the device sends — so a fix-synchronous tick
  // (runtime.tick_sync: fix) receives its fix at the simulated time the frame was written.
  class WaitingSerial final : public hal::ByteStream {
   public:
    explicit WaitingSerial(SimBridge& bridge) : bridge_(bridge) {}
    hal::ReadResult read(std::uint8_t* data, std::size_t capacity,
                         int timeout_ms) noexcept override;

   private:
    SimBridge& bridge_;
  };
  // The next time anything happens in the world (physics step, sample, message), at most
  // deadline_ns.
  std::int64_t next_event_ns(std::int64_t deadline_ns) const noexcept;

  struct PendingFix {
    std::int64_t measured_ns = 0;
    std::int64_t emit_ns = 0;
    double x_m = 0.0, y_m = 0.0;
  };

  // A periodic event on an absolute grid t_k = kStartNs + round(k·period) (no drift).
  struct Schedule {
    double period_ns = 0.0;
    std::uint64_t k = 0;
    bool enabled = false;
    std::int64_t next() const noexcept;
  };

  void read_actuators() noexcept;
  void integrate(std::int64_t to_ns);
  void measure_position(std::int64_t t_ns);
  void emit_fixes(std::int64_t t_ns);
  void emit_imu(std::int64_t t_ns);
  void publish_neighbours(std::int64_t t_ns);
  void publish_depth(std::int64_t t_ns);
  void publish_leader(std::int64_t t_ns);
  double depth_to_obstacle_m(int lane) const noexcept;
  int ego_lane() const noexcept;
  void update_neighbours(std::int64_t t_ns) noexcept;
  void check_trigger(std::int64_t t_ns) noexcept;
  void append(const std::uint8_t* data, std::size_t size);
  void flush_serial();
  void wait_delivery();
  void pace(std::int64_t deadline_ns) noexcept;

  runtime::DaemonConfig config_;
  runtime::SimConfig sim_;
  SimBridgeOptions options_;
  lcm::LCM* lcm_;
  std::function<std::uint64_t()> delivered_;
  std::string neighbour_channel_;

  SimClock clock_;
  std::int64_t now_ns_ = kStartNs;
  std::int64_t epoch0_us_ = 0;
  std::int64_t physics_step_ns_ = 0;
  double duration_ns_ = 0.0;
  std::atomic<bool> finished_{false};
  double start_centre_y_m_ = 0.0;
  std::uint8_t hedgehog_address_ = 1;

  sim::SimVehicle vehicle_;
  hal::mock::MockPca9685 pca_;
  hal::linux_::PseudoTerminal pty_;
  std::unique_ptr<hal::linux_::SerialPort> serial_;
  WaitingSerial waiting_serial_{*this};
  math::Random position_rng_;
  math::Random gyro_rng_;
  // The effects' processes (effects.hpp), each on its own stream seeded from sim.seed.
  struct EffectProcesses {
    GaussMarkov position_error_x, position_error_y;  // AR(1) Marvelmind error (correlation > 0)
    FixDropout dropout;
    GyroBias gyro_bias;
    DisturbanceSource disturbances;
  };
  static EffectProcesses effect_processes(const runtime::SimConfig& sim, double control_period_s);
  EffectProcesses effects_;

  // Actuator decoding.
  double steering_rad_ = 0.0;
  double servo_deg_ = 90.0;
  double commanded_speed_mps_ = 0.0;
  bool esc_armed_ = false;
  bool esc_forward_ = false;  // last driven forward: a reverse pulse brakes until neutral

  Schedule physics_, position_, imu_, neighbour_schedule_, depth_schedule_;
  std::string depth_channel_;
  std::string leader_channel_;
  int leader_index_ = -1;  // the scripted neighbour that broadcasts leader_t (platoon), or -1
  double leader_last_speed_mps_ = 0.0;
  std::int64_t leader_last_ns_ = -1;
  struct DepthReading {
    double centre_m = 0.0, left_m = 0.0, right_m = 0.0;
  } depth_;
  std::vector<PendingFix> pending_;  // latency queue, capacity fixed at construction
  std::size_t pending_head_ = 0, pending_count_ = 0;
  std::int64_t latency_ns_ = 0;

  std::vector<std::uint8_t> out_;  // bytes of this advance, capacity fixed
  std::size_t out_size_ = 0;
  std::size_t wait_target_ = 0;  // what must be readable when the advance ends
  bool wrote_ = false;

  std::vector<NeighbourState> neighbour_states_;
  std::vector<double> trigger_base_m_;               // position at the trigger, per neighbour
  std::vector<std::int64_t> neighbour_triggers_ns_;  // per neighbour; -1 = not yet
  std::uint64_t published_ = 0;                      // LCM messages: neighbours, leader, depth
  std::vector<std::uint8_t> lcm_buffer_;

  std::int64_t wall_start_ns_ = 0;
  SimCounters counters_;
};

}  // namespace adpilot::sim
