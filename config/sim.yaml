# The simulated car and the lane-change experiment: `adpilot sim lane-change` and tools/run-demo.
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
  speed_mps: 0.3

lane:
  width_m: 0.3      # the report's track: two lanes 0.3 m wide
  length_m: 4.5

control:
  sample_time_s: 0.083
  k0: [0.0047, -0.0447, 2.0002, 0.0002]   # the report's initial stabilising gain (Table 2)
  q_diag: [1, 1, 1, 1]
  r_diag: [1]
  learning_samples: 100                    # Fig. 7: learn for 100 steps
  epsilon: 1.0e-9                          # stop when ||P_j - P_{j-1}||_F < epsilon
  max_iterations: 30

exploration:          # eta_k = amplitude/count * sum_i sin(omega_i k t_s + phi_i)
  amplitude_rad: 0.2
  omega_min_rad_s: 0.5
  omega_max_rad_s: 30.0   # below the Nyquist limit pi / t_s = 37.85 rad/s
  count: 10
  seed: 1

sim:
  discretisation: zoh
  test_steps: 200
  measurement_noise_std: 0.0   # added to the states the learner sees (m, m/s, rad, rad/s)
  seed: 7
