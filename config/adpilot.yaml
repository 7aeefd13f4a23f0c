# adpilotd on the car (Jetson AGX Xavier + Marvelmind + PCA9685 on a 1:10 TRX-4).
# Checked as a whole before anything is enabled: `adpilotd --check-config config/adpilot.yaml`.
# Every error names the file, the line, the key and the allowed range; unknown keys are errors.
#
# Units are in the key names (_m, _s, _us, _hz, _rad, _deg, _mps). Keys marked (required) must be
# present; every other key may be left out and then takes the default written here. Sections
# devices, vehicle, lane, control, exploration and storage are required; pwm, schedule, safety,
# estimator, telemetry and runtime are optional. A `sim:` section makes it a simulator
# configuration (see config/sim.yaml); the car has none.
# Relative paths: storage.gains_path is relative to the working directory (systemd: WorkingDirectory);
# sim.scenario is relative to the configuration file's directory.

devices:
  # (required) Marvelmind modem / hedgehog USB serial port. Prefer the stable by-id name, e.g.
  # /dev/serial/by-id/usb-Marvelmind_Robotics_Marvelmind_Hedgehog_*-if00 (ls /dev/serial/by-id).
  serial_device: /dev/serial/by-id/usb-Marvelmind_Robotics_Marvelmind_Hedgehog_00000000-if00
  serial_baud: 115200          # Bd; ignored by USB CDC, 500000 for a UART hedgehog; [1200, 4000000]
  hedgehog_address: 0          # 0 = any hedgehog, else only this address; [0, 255]
  i2c_device: /dev/i2c-8       # (required) Jetson AGX Xavier 40-pin header pins 3 (SDA) / 5 (SCL)
  pca9685_address: 0x40        # 7-bit I2C address (hex or decimal); [0x03, 0x77]
  steering_channel: 0          # PCA9685 output for the steering servo; [0, 15]
  throttle_channel: 1          # PCA9685 output for the ESC; [0, 15], != steering_channel
  joystick_device: ""          # e.g. /dev/input/js0; "" = no joystick
  joystick:                    # Linux joystick API numbering (jstest /dev/input/js0)
    steering_axis: 0           # [0, 31], != throttle_axis
    invert_steering: false     # mapped steering is + = right
    throttle_axis: 1           # [0, 31]
    invert_throttle: true      # sticks report "up" as negative; mapped throttle is + = forward
    deadzone: 0.08             # fraction of full scale treated as 0; [0, 0.5)
    engage_max_throttle: 0.1   # manual engages only while |throttle| <= this; [0, 1]
    manual_button: 4           # deadman: hold to drive manually (LB); buttons [0, 31], distinct
    engage_autonomous_button: 0  # press: request autonomous mode (A)
    reverse_button: 2          # hold: throttle drives backwards (X)
    estop_button: 1            # press: emergency stop (B)
    change_left_button: 3      # press: request a lane change to the left (Y)
    change_right_button: 5     # press: request a lane change to the right (RB)

pwm:
  chip:                        # PCA9685 (datasheet rev. 4)
    frequency_hz: 50.0         # servo / ESC frame rate; reachable with prescale 3..255 (24..1526 Hz)
    oscillator_hz: 25000000.0  # calibrated internal oscillator; [20e6, 30e6] (nominal 25 MHz)
    oscillator_wait_us: 700    # after wake before RESTART; [500, 100000] (§7.3.1: 500 µs)
    health_check_period_us: 200000  # MODE1/MODE2/PRE_SCALE read-back period; >= 1000
    retry_period_us: 500000    # between bring-up attempts after a failure; >= 0
    max_consecutive_failures: 5  # failed transfers in a row → device lost; [1, 1000]
  steering:                    # three-point servo calibration (linkage is not linear)
    centre_pulse_us: 1500.0    # wheels straight (servo 90°); strictly between the two below
    pulse_at_60_deg_us: 1167.0   # servo 60° (−30°); [800, 2200]
    pulse_at_120_deg_us: 1833.0  # servo 120° (+30°); [800, 2200]
    limit_deg: 30.0            # |servo − 90°| allowed; (0, 30] (mechanical stop at 35°)
    max_rate_deg_per_s: 360.0  # slew limit; > 0
  esc:                         # Traxxas ESC, open-loop speed → pulse (bench calibration)
    neutral_pulse_us: 1500.0   # pulses [800, 2200], ordered reverse_max < reverse_start <
    forward_start_pulse_us: 1560.0  #   neutral < forward_start < forward_max
    forward_max_pulse_us: 1700.0
    forward_max_speed_mps: 1.0   # speed measured at forward_max_pulse_us; > 0
    reverse_start_pulse_us: 1440.0
    reverse_max_pulse_us: 1300.0
    reverse_max_speed_mps: 0.5   # > 0
    speed_deadband_mps: 0.02     # |speed| below this is neutral; [0, min(top speeds))
    brake_before_reverse: true   # Traxxas: brake, neutral, then reverse
    brake_pulse_us: 1300.0       # <= reverse_start_pulse_us
    brake_s: 0.3                 # >= 0
    neutral_dwell_s: 0.1         # >= 0.06 (3 frames at 50 Hz)
    max_accel_mps2: 1.0          # speed slew away from zero; > 0
    max_decel_mps2: 3.0          # speed slew towards zero; > 0
    arming_s: 1.0                # neutral held at start so the ESC arms; >= 0

vehicle:                       # eqs. (1)-(2); our nominal TRX-4 (the report gives no numbers)
  mass_kg: 3.0                 # (required) [0.05, 5000]
  yaw_inertia_kgm2: 0.077      # (required) I_z; [1e-5, 1e4]
  cornering_front_n_per_rad: 5.0  # (required) C_af per tyre; [1e-3, 1e6]
  cornering_rear_n_per_rad: 5.0   # (required) C_ar per tyre; [1e-3, 1e6]
  cg_to_front_m: 0.156         # (required) l_f; [1e-3, 10]
  cg_to_rear_m: 0.156          # (required) l_r; [1e-3, 10]
  speed_mps: 0.3               # nominal V_x of the model; [0.01, 100]; default control.cruise_speed_mps
  length_m: 0.5                # body length (the hedgehog sits at its centre); [0.05, 10]
  # sample_time_s is not a key: it is control.sample_time_s.

lane:                          # straight track along the map's +X axis
  width_m: 0.3                 # (required) [0.05, 10]; the report's two 0.3 m lanes
  length_m: 4.5                # informative; [0.1, 1e5]
  count: 2                     # lanes 0 (rightmost) .. count-1; [1, 127]
  lane0_centre_y_m: 0.0        # map Y of lane 0's centre line; lane i at + i·width_m; [-1e5, 1e5]
  road_start_x_m: 0.0          # map X where the along-road s is 0; [-1e5, 1e5]
  start_lane: 0                # [0, count-1]
  # model_y_left: x1 = Y − T_y (consistent with eq. (2) in a right-handed map, +Y left of travel);
  # report_eq3: x1 = T_y − Y as printed. Model-based gains (K0, K*) need model_y_left.
  convention: model_y_left     # model_y_left | report_eq3; also the estimator's convention

control:                       # u = −K(speed)·x, learning by Algorithm 2
  sample_time_s: 0.083         # (required) t_s, the loop period; [0.001, 1]
  k0: kinematic                # (required) the initial stabilising gain: `kinematic` = LQR of the
  #                            # kinematic bicycle model at cruise_speed_mps (needs only l_f + l_r;
  #                            # rho(A - B K0) 0.986 here), or 4 numbers, e.g. the report's Table 2
  #                            # [0.0047, -0.0447, 2.0002, 0.0002] (rho 0.99996: barely stable)
  q_diag: [1, 1, 1, 1]         # (required) Q = diag(q); entries [0, 1e9]
  r_diag: [1]                  # (required) R (1x1); [1e-9, 1e9]
  learning_samples: 100        # transitions per speed bin before learning; [1, 1000000]
  epsilon: 1.0e-9              # stop when ||P_j − P_{j−1}||_F < epsilon; [1e-15, 1e3]
  max_iterations: 30           # policy evaluations at most; [1, 64]
  rank_tolerance: 1.0e-10      # rank condition (17): singular values below tol·σ_max; [1e-16, 1e-2]
  speed_bin_edges_mps: [0.0, 0.4, 1.0]  # 2..17 strictly increasing edges >= 0 covering both speeds
  fallback_to_nearest_learned: true   # unlearned bin: nearest learned gain (true) or K0 (false)
  learn: true                  # collect, explore and learn at all
  learn_from: window           # window: identify the car from the raw fixes, gyro and steering,
  #                            # then Algorithm 2 on the smoothed states (helper thread);
  #                            # states: Algorithm 2 on the estimator's states (the report's)
  window_timeout_s: 10.0       # a window's learning must finish within this; [0.1, 600]
  identify: c                  # what the window's identification fits, comma-separated: c (front =
  #                            # rear stiffness), cf, cr, iz, tau (the servo's lag; needs the key
  #                            # below > 0 as its start). The servo's and the tyres' lags are two
  #                            # first-order lags the data cannot tell apart: measure tau instead
  servo_time_constant_s: 0.0   # the steering servo's lag in the model (tau d/dt delta = u - delta):
  #                            # 0 = none; measure it on the bench (wheels up, a command step, the
  #                            # time to 63 %); with it learning uses a 5-state model and the best
  #                            # 4-entry gain on it (README, "Learning on the car"); [0, 1]
  trial:                       # every gain through the model checks then drives lane keeping under
    #                          # watch; a breach reverts to the previous gain at once (logged)
    duration_s: 10.0           # lane-keeping time watched; 0 = accept after the model checks; [0, 600]
    max_offset_m: 0.1          # |x1| about the lane centre; [0.001, lane.width_m / 2)
    max_heading_rad: 0.2       # |x3|; [0.001, pi/2]
    cost_factor: 3.0           # measured cost <= factor x the previous gain's per tick; [1, 1e6]
    wait_s: 10.0               # it starts once |x1|, |x3| are within half the bounds, waiting at
    #                          # most this (the previous gain drives); then it starts where the car
    #                          # is, each bound widened to the start + half of it; 0 = start at
    #                          # once against the bounds as written; [0, 600]
  cruise_speed_mps: 0.3        # driving type 1 (Table 1); [0.01, pwm.esc.forward_max_speed_mps]
  follow_speed_mps: 0.5        # driving type 2 (Table 1); [0.01, pwm.esc.forward_max_speed_mps]
  max_steering_rad: 0.5235987755982988  # |u| clamp; [0.001, pwm.steering.limit_deg in rad]
  # What the lane controller feeds back: state = u = −K·x from the estimated state (Algorithm 2);
  # output = u = −K̃·z from the measured outputs only, z = [u_k−1, u_k−2, y_k−1, y_k−2] with
  # y = (x1 lateral offset, x3 heading error), no velocity estimates (Algorithm 4, N = 2).
  feedback: state
  output_feedback:             # used with feedback: output
    # k0: [..6 values..]       # K̃0 on z; default K0·Θ(v) per speed bin (the same law as K0
    #                          # on the nominal model; `adpilotd --check-config` prints it and ρ)
    epsilon: 1.0e-5            # ||P̃_j − P̃_{j−1}||_F < epsilon; [1e-15, 1e3]
    max_iterations: 30         # [1, 64]
    rank_tolerance: 1.0e-13    # rank condition (30); [1e-16, 1e-2]

exploration:                   # (all required) η_k = amplitude/count · Σ sin(ω_i k t_s + φ_i)
  amplitude_rad: 0.2           # [0, 1]
  omega_min_rad_s: 0.5         # > 0
  omega_max_rad_s: 30.0        # [omega_min_rad_s, π/t_s) (37.85 rad/s at t_s = 0.083 s)
  count: 10                    # sinusoids; [1, 64]
  seed: 1                      # integer >= 0

# Lane-change requests: list of {time_s [0, 86400], request: left | right | cancel,
# after_learning: false (time from the start) | true (time from the first accepted gain,
# needs control.learn: true)}. Empty on the car: requests come from LCM or the joystick.
schedule: []

safety:
  gap:                         # inequalities (4): S_i = L + h·v_i
    headway_s: 0.5             # h; [0, 10]
    standstill_m: 0.5          # L ("length of vehicle"); (0, 100]
    max_age_us: 200000         # neighbour data older than this is stale; (0, 10000000]
    max_future_us: 100000      # allowed clock offset between hosts; [0, 10000000]
    forget_after_us: 2000000   # a neighbour not reported for this long is forgotten; until then
                               # its stale track keeps its slot unsafe; [max_age_us, 6e7]
  manoeuvre:
    start_margin_m: 0.05       # extra margin over S_i to start a change; [0, 100]
    converged_x1_m: 0.03       # |x1| bound for "converged"; (0, 10] and < lane.width_m / 2
    converged_x3_rad: 0.05     # |x3| bound; (0, 1.57]
    dwell_s: 0.5               # converged this long → done; [0, 60]
    request_wait_s: 0.0        # an unsafe request waits this long for a gap; [0, 600]; 0 = refuse
    follow_after_abort: false  # after an abort: follow (type 2) instead of keep (type 1)
    # lane_count is not a key: it is lane.count.
  position_stale_us: 300000    # no fix this long → neutral (FAULT_POSITION_STALE); [1000, 1e7]
  overrun_streak_limit: 5      # consecutive loop overruns → neutral; [1, 1000]
  i2c_failure_limit: 3         # consecutive failed PCA9685 writes → neutral; [1, 1000]
  on_fault: hold               # hold (neutral until cleared and ENGAGE) | exit (systemd restarts)
  engage_on_start: false       # true: drive as soon as arming and the first fix are done; false:
                               #   wait for ENGAGE (adpilot command engage, or the joystick)
  command_timeout_us: 2000000  # no operator command this long → neutral (FAULT_COMMAND_TIMEOUT);
                               #   keep `adpilot command heartbeat --every 0.2` running on the
                               #   ground station (joystick manual driving needs none);
                               #   0 = none; [0, 6e7]
  plausibility:                # fixes and estimates that cannot be real → FAULT_IMPLAUSIBLE_POSITION
    map_x_m: [-50, 50]         # fixes outside the beacons' map are dropped; [min, max] in m
    map_y_m: [-50, 50]         #   (the lane centres must lie inside map_y_m)
    max_speed_mps: 2.0         # a fix farther than max_jump_m + max_speed_mps·dt from the
    max_jump_m: 0.5            #   previous one is dropped; (0, 20] m/s, (0, 100] m
    off_road_m: 0.5            # the estimate this far outside the outer lane edges: neutral; [0, 100]
    hold_us: 1000000           # the fault holds until fixes are plausible this long; [0, 6e7]

estimator:                     # pose filter (EKF); 1σ noises
  position_std_m: 0.02         # Marvelmind ±2 cm; (0, 1]
  yaw_rate_std_radps: 0.02     # (0, 1]
  heading_std_rad: 0.05        # fused IMU heading; (0, π]
  accel_noise_mps2: 0.2        # process noise σ of v̇; (0, 50]
  yaw_accel_noise_radps2: 0.5  # σ of ω̇; (0, 100]
  position_walk_std_m: 0.003   # m/√s; [0, 1]
  initial_heading_rad: 0.0     # [−π, π]
  initial_heading_std_rad: 0.1   # the car is set down along its lane (±6°); (0, 2π]
  initial_speed_std_mps: 1.0     # (0, 20]
  initial_yaw_rate_std_radps: 0.5  # (0, 20]
  position_gate_chi2: 13.8     # innovation gate (2 dof, 99.9 %); 0 = off, else [4, ∞)
  max_consecutive_gated: 5     # gated fixes in a row → re-initialise; [1, 1000]
  max_sample_lag_us: 250000    # late samples replayed up to this; [0, 5000000]
  fix_stale_limit_us: 300000   # "fix stale" after this; (0, 60000000]
  max_predict_step_s: 0.02     # prediction substep; [0.0001, 0.5]
  gyro_z_sign: 1.0             # +1 or −1 (mirrored map / upside-down IMU)
  # lateral_convention is not a key: it is lane.convention.

telemetry:                     # LCM
  url: "udpm://239.255.76.67:7667?ttl=0"  # non-empty; ttl=0 keeps traffic on this host
  outputs:                     # names 1..63 of [A-Za-z0-9_], all distinct; max_rate_hz [0, 1e6], 0 = no limit
    vehicle_state: {name: ADPILOT_STATE, max_rate_hz: 50.0, enabled: true}
    actuator_command: {name: ADPILOT_ACTUATOR, max_rate_hz: 50.0, enabled: true}
    adp_status: {name: ADPILOT_ADP, max_rate_hz: 10.0, enabled: true}
    gap_status: {name: ADPILOT_GAP, max_rate_hz: 20.0, enabled: true}
    health: {name: ADPILOT_HEALTH, max_rate_hz: 2.0, enabled: true}
  inputs:
    neighbours: ADPILOT_NEIGHBOURS
    command: ADPILOT_COMMAND
    depth: ADPILOT_DEPTH
    leader: ADPILOT_LEADER
  limits:                      # inbound messages failing these are dropped and counted
    own_vehicle_id: 1          # commands must be addressed to it; [0, 2^31-1]
    known_vehicle_ids: [2, 3, 4]  # neighbours / leader / V2V senders; not own_vehicle_id
    known_roadside_ids: [100]
    lane_count: 3              # valid lanes 0..lane_count-1; [lane.count, 127];
                               # default max(3, lane.count)
    max_abs_position_m: 100000.0  # all limits below: > 0
    max_abs_speed_mps: 40.0
    max_abs_accel_mps2: 20.0
    max_depth_range_m: 100.0
    max_age_us_neighbours: 200000
    max_age_us_command: 500000
    max_age_us_depth: 200000
    max_age_us_leader: 200000
    max_future_us: 100000      # freshness is judged on the host's wall clock now (a clock step
                               # does not lock inputs out); STOP / DISENGAGE pass whatever utime
    max_rate_hz:               # per input channel, msg/s; 0 = no limit, else [1, 1e6] (a file
                               # with a sim: section defaults to 0); token bucket, burst
                               # max(16, rate/4). Neighbours, depth and leader traffic over it is
                               # dropped unread; commands are never dropped for rate (their limit
                               # only raises health_t.INBOUND_FLOOD). Defaults as shown.
      neighbours: 500.0
      command: 100.0
      depth: 500.0
      leader: 500.0
  auth:                        # HMAC-SHA256 of inbound messages (docs/authentication.md)
    enabled: true              # default false (the simulator); the car ships with it on
    key_file: /etc/adpilot/fleet.key  # 64 hex digits or 32 bytes, owned by root or the service
                               # user, mode 0600 or 0400: otherwise adpilotd refuses to start
    sender_ids: [200]          # ids that may sign (operator stations; cars / roadside units when
                               # required below); 1..16 distinct ids in [0, 2^31-1]
    require_leader: false      # leader_t must be signed (by its own vehicle_id); default false
    require_neighbours: false  # neighbours_t must be signed (by its sender_id); default false
    accept_unauthenticated_stop: true  # STOP / DISENGAGE unsigned; default true (only safer)
  handle_batch: 16             # inbound messages per wake-up; [1, 100000]

depth:                         # optional: depth-camera rules of the report's Figs. 16-17 on
                               # ADPILOT_DEPTH (depth_t from a camera process)
  enabled: false               # default false
  obstacle_centre_m: 1.0       # holding a lane, centre < this and left > clear_left_m: change
  clear_left_m: 1.5            #   to the left; both (0, 100] m
  emergency_centre_m: 1.0      # in the new lane, centre < this: emergency stop (neutral, latched
                               #   until an ENGAGE); (0, 100] m
  max_age_us: 300000           # readings older than this are ignored; [1000, 10000000]

platoon:                       # optional: after a completed lane change, follow the V2V leader
                               # (leader_t on ADPILOT_LEADER) in the new lane (report part 3)
  enabled: false               # default false
  leader_id: 2                 # the leader_t vehicle_id to follow; [0, 2^31)
  standstill_m: 0.8            # d_s of eq. (39), hedgehog to hedgehog (0.5 m cars); [0.2, 10]
  headway_s: 1.0               # t_h of eq. (39): d = d_s + v·t_h; [0.1, 5]
  gain_per_s: 0.5              # feedback-linearisation gain k; [0.01, 5], k·t_s <= 0.5
  max_speed_mps: 0.5           # speed command limit (driving type 3); [0.01, 4]
  max_accel_mps2: 0.5          # [0.01, 5]
  max_decel_mps2: 1.0          # braking on a fault; [0.01, 10]
  max_steering_rad: 0.5235987755982988  # [0.01, 35° in rad]
  leader_max_age_us: 200000    # older leader data is a fault: brake, keep the lane; [1000, 2e6]
  min_distance_m: 0.6          # closer than this: speed command 0 at once; [0.05, 10], < d_s

runtime:
  realtime_policy: warn        # enforce (any failed step is fatal) | warn (report and continue)
  lock_memory: true            # mlockall(MCL_CURRENT | MCL_FUTURE)
  stack_prefault_bytes: 262144 # [0, 67108864]; 0 = skip
  fifo_priority: 80            # SCHED_FIFO priority [1, 99]; 0 = leave the scheduler alone
  cpu_affinity: [2]            # CPUs for the loop thread, distinct [0, 1023]; [] = leave alone
  health_rate_hz: 2.0          # health_t window; [0.01, 1/t_s]
  watchdog_margin: 0.5         # WATCHDOG=1 every margin·WatchdogSec; [0.05, 0.9]
  log_level: info              # least important log priority written: error | warning | notice |
  #                            # info | debug; under systemd each line carries its priority
  #                            # (journalctl -u adpilotd -p warning: faults, refusals, reverts)
  tick_sync: fix               # fix: each tick just after a position fix arrives (it wakes 2 ms
  #                            # before the expected arrival and reads the port until the fix
  #                            # comes), so the steering is computed from a fix < 1 ms old
  #                            # instead of up to a fix period (16 Hz: 62.5 ms); ticks are then
  #                            # 1 or 2 fix periods apart, 1/t_s on average. grid: every t_s.
  #                            # fix needs control.feedback: state and learn_from: window.
  #                            # Default: fix here, grid with a sim: section
  tick_margin_s: 0.002         # how long past the expected arrival a tick waits for its fix; [0, 0.05]

storage:
  gains_path: /var/lib/adpilot/gains.txt  # (required) learned gains, kept across restarts
  # output_gains_path: /var/lib/adpilot/gains-output.txt  # K̃ of feedback: output; default:
  #                          # gains_path with "-output" before the extension; != gains_path
  # windows_dir: /var/lib/adpilot/windows  # raw learning windows (t,u,y,r,v CSV, one per
  #                          # learning attempt); default: "windows" beside gains_path
