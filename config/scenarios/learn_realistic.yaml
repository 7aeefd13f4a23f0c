# Scenario for the daemon's simulator: learn_and_change.yaml's run (learn bin 0 from 100 steps,
# then change lane to the left) against a simulated car that is NOT the fitted model of eqs.
# (1)-(2): the `sim:` block switches on the realistic set of effects (README, "The simulated car"):
# servo lag 0.05 s, Fiala tyres (mu 0.8), gyro bias 0.005 rad/s drifting 1e-4 rad/s/sqrt(s),
# gyro noise 0.002 rad/s, Marvelmind errors of 2 cm correlated over 0.2 s, 5 % of the fixes lost,
# fixes 50 ms old, small lateral gusts (0.05 N, 0.5 s) and floor roughness (0.01 rad/s).
#   adpilotd --sim config/sim.yaml --scenario config/scenarios/learn_realistic.yaml
# A scenario's `sim:` block may set the effect keys and position_noise_m, gyro_noise_radps,
# position_latency_s (ranges as in config/sim.yaml's sim: section); it starts from what the
# configuration file set, and `realistic: true` fills every key the block does not write (also
# those the file writes). Another scenario loaded afterwards starts from the file again.
#
# Format of the other keys: config/scenarios/learn_and_change.yaml.
sim:
  realistic: true
neighbours:
  - id: 2                      # leader in the origin lane: 20 m ahead, same speed (LC)
    lane: 0
    start_position_m: 20.0
    speed_profile: [[0.0, 0.3]]
  - id: 3                      # follower in the target lane: 20 m behind, same speed (FT)
    lane: 1
    start_position_m: -20.0
    speed_profile: [[0.0, 0.3]]
requests:
  - time_s: 2.0
    request: left
    after_learning: true
duration_s: 45.0
