# The simulated car and the lane-change experiment: `adpilot sim lane-change` and tools/run-demo,
# and the daemon's simulator configuration (`adpilotd --config config/sim.yaml`): both loaders read
# this one file. The sections vehicle, lane, control, exploration and sim are shared; the offline
# experiment ignores the daemon-only sections and keys. Every key is documented (meaning, unit,
# allowed range, default) in config/adpilot.yaml; here only what differs from the car is commented.
# Units are in the key names. The simulator uses the exact zero-order-hold form of eqs. (1)-(2)
# (sim.discretisation: zoh); the report's forward-Euler form is available as `euler`.
#
# The car is our own nominal 1:10 TRX-4 with the Jetson on board (the report gives no
# parameters): 3.0 kg, I_z from a 0.5 m x 0.24 m box, 312 mm wheelbase split evenly, and an
# effective cornering stiffness of 5 N/rad per tyre for a smooth lab floor. With these numbers
# the report's K0 is stabilising in both forms (rho(A - B K0) = 0.99994: a very slow lateral
# mode), the open-loop Euler form is marginal (rho = 1.0) and the model-based optimum for
# Q = I4, R = 1 is K* = [0.7465, 0.0455, 0.9484, 0.1211].
vehicle:
  mass_kg: 3.0
  yaw_inertia_kgm2: 0.077
  cornering_front_n_per_rad: 5.0
  cornering_rear_n_per_rad: 5.0
  cg_to_front_m: 0.156
  cg_to_rear_m: 0.156
  speed_mps: 0.3     # nominal speed of the model (the offline experiment drives at it)
  length_m: 0.5      # body length; the hedgehog sits at its centre

lane:
  width_m: 0.3      # the report's track: two lanes 0.3 m wide
  length_m: 4.5
  count: 2
  lane0_centre_y_m: 0.0
  road_start_x_m: 0.0
  start_lane: 0
  convention: model_y_left

control:
  sample_time_s: 0.083
  k0: [0.0047, -0.0447, 2.0002, 0.0002]   # the report's initial stabilising gain (Table 2)
  q_diag: [1, 1, 1, 1]
  r_diag: [1]
  learning_samples: 100                    # Fig. 7: learn for 100 steps
  epsilon: 1.0e-9                          # stop when ||P_j - P_{j-1}||_F < epsilon
  max_iterations: 30
  rank_tolerance: 1.0e-10
  speed_bin_edges_mps: [0.0, 0.4, 1.0]    # bin 0 learns at cruise, bin 1 borrows its gain
  fallback_to_nearest_learned: true
  learn: true
  learn_from: window                       # (with the truth as learning state: from states)
  trial:                                   # the guarded trial of each learned gain
    duration_s: 1.5                        # short here: the scenarios request a change 2 s after learning
    wait_s: 1.5
  cruise_speed_mps: 0.3
  follow_speed_mps: 0.5
  max_steering_rad: 0.5235987755982988
  feedback: state                          # state | output (adpilotd --feedback output)

exploration:          # eta_k = amplitude/count * sum_i sin(omega_i k t_s + phi_i)
  amplitude_rad: 0.2
  omega_min_rad_s: 0.5
  omega_max_rad_s: 30.0   # below the Nyquist limit pi / t_s = 37.85 rad/s
  count: 10
  seed: 1

sim:
  # Shared: the plant's form (also the daemon simulator's) and the noise seed.
  discretisation: zoh
  seed: 7
  # Offline experiment only (`adpilot sim lane-change`).
  test_steps: 200
  measurement_noise_std: 0.0   # added to the states the learner sees (m, m/s, rad, rad/s)
  # Daemon simulator only (config/adpilot.yaml has no sim section).
  physics_step_s: 0.010375     # t_s / 8; t_s / physics_step_s must be an integer
  speed_time_constant_s: 0.1   # first-order lag of the speed behind the ESC command; [0, 10]
  initial_x1_m: 0.0            # start offset from the start lane's centre; [-width, width]
  initial_heading_rad: 0.0     # [-pi/2, pi/2]
  position_rate_hz: 16.0       # simulated Marvelmind fixes; [0.1, 1000]
  imu_rate_hz: 100.0           # [0.1, 10000]
  position_noise_m: 0.0        # 1 sigma; 0 = exact (still quantised to mm); [0, 1]
  gyro_noise_radps: 0.0        # 1 sigma; [0, 10]
  position_latency_s: 0.0      # age of a fix when its frame is written; [0, 1]
  # Effects: where the simulated car departs from the fitted model of eqs. (1)-(2) and from
  # white sensor noise (README, "The simulated car"). All off by default, so the plant is the
  # linear model exactly; uncomment to switch one on.
  # realistic: false           # true: the realistic set for every effect key not written here
  #                            # (also position_noise_m, gyro_noise_radps, position_latency_s,
  #                            # which this file writes); scenarios/learn_realistic.yaml uses it
  # servo_time_constant_s: 0.0 # road-wheel lag behind the command, first order; 0 = off; [0, 1]
  # tyre_model: linear         # linear | fiala (brush model saturating at mu * F_z, RK4)
  # tyre_friction_mu: 0.8      # fiala only; (0, 2]
  # gyro_bias_radps: 0.0       # constant gyro bias; [-1, 1]
  # gyro_bias_walk_radps_per_sqrt_s: 0.0  # random walk of the bias; 0 = off; [0, 1]
  # position_noise_correlation_s: 0.0     # Gauss-Markov (AR(1)) time constant of the fix
  #                            # error, position_noise_m its stationary sigma; 0 = white; [0, 10]
  # position_dropout_probability: 0.0     # each fix lost independently; 0 = off; [0, 1)
  # position_dropout_burst_s: 0.0         # a dropout loses every fix for this long; 0 = one;
  #                            # [0, 10]
  # lateral_gust_n: 0.0        # sigma of a Gauss-Markov side force; 0 = off; [0, 100]
  # lateral_gust_time_constant_s: 0.5     # its time constant; (0, 10]
  # floor_roughness_radps: 0.0 # sigma of the yaw-rate kick of a white yaw disturbance per
  #                            # control period; 0 = off; [0, 10]
  # What the learner is fed: `truth` = the simulated car's true lateral state (checks the whole
  # learning path through the daemon against K*: recovered to ~1e-13), `estimate` = the Kalman
  # filter's states from the simulated Marvelmind frames, as on the car. With `estimate` the
  # daemon learns from the raw window (control.learn_from: window: output-error identification
  # from the fixes and gyro samples, not from the filter's states) and gets K to about 0.17 %
  # from exact fixes (README, "Learning on the car").
  learning_state: truth        # estimate | truth
  neighbour_rate_hz: 10.0      # neighbour_t publication; [0.1, 1000]
  depth_rate_hz: 15.0          # simulated depth_t from the scenario's obstacles; [0.1, 1000]
  depth_max_range_m: 4.0       # "nothing seen"; [0.1, telemetry.limits.max_depth_range_m]
  duration_s: 60.0             # headless run length; the scenario's duration_s overrides it
  scenario: scenarios/learn_and_change.yaml   # relative to this file's directory

# ---- daemon-only sections (the offline experiment ignores them) ----

devices:                       # the simulator replaces both with its pty and mock PCA9685
  serial_device: /dev/null
  i2c_device: /dev/null
  steering_channel: 0
  throttle_channel: 1

schedule: []                   # the scenario's requests are added to this list

safety:
  gap:
    headway_s: 0.5             # h in S = L + h v
    standstill_m: 0.5          # L
    max_age_us: 200000
  manoeuvre:
    start_margin_m: 0.05
    converged_x1_m: 0.03
    converged_x3_rad: 0.05
    dwell_s: 0.5
  on_fault: exit               # a headless run ends at the first fault
  engage_on_start: true

depth:                         # depth-camera rules (Figs. 16-17); scenarios with `obstacles:`
  enabled: true
  obstacle_centre_m: 1.0       # centre < this: obstacle ahead; (0, 100] m
  clear_left_m: 1.5            # left > this: left lane clear; (0, 100] m
  emergency_centre_m: 1.0      # in the new lane, centre < this: emergency stop; (0, 100] m
  max_age_us: 300000           # older readings are ignored; [1000, 10000000]
runtime:
  realtime_policy: warn        # CI and laptops have no real-time privileges
  lock_memory: false
  fifo_priority: 0
  cpu_affinity: []
  # tick_sync: grid            # the default with a sim: section; fix runs the car's
  #                            # fix-synchronous ticks (needs sim.learning_state: estimate)

storage:
  gains_path: results/sim-gains.txt   # relative to the working directory (not to this file)
