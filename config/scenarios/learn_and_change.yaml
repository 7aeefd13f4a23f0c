# Scenario for the daemon's simulator (config/sim.yaml: sim.scenario): learn, then change lane.
# The ego car starts in lane 0 at s = 0 and cruises at control.cruise_speed_mps = 0.3 m/s while
# bin 0 collects control.learning_samples = 100 transitions (100 x 0.083 s = 8.3 s), learns, and
# 2 s after the first accepted gain asks for a change to the left (lane 1). Both neighbours are
# far away, so every inequality of (4) holds throughout and the change completes.
#
# Format (all keys in SI units, times on the simulation clock from the start):
#   neighbours: list of
#     id: vehicle id (must be in telemetry.limits.known_vehicle_ids, distinct)
#     lane: 0 .. lane.count-1
#     start_position_m: along-road s at t = 0 (the ego starts at 0)
#     speed_profile: [[time_s, speed_mps], ...] knots, times strictly increasing from >= 0,
#                    speeds in [0, telemetry.limits.max_abs_speed_mps]; piecewise linear, the last
#                    speed holds; before the first knot the first speed holds
#     trigger_lateral_offset_m: optional, default 0 (profile on simulation time); > 0: the
#                    profile's time 0 is when the ego first moves this far from its start lane's
#                    centre line; [0, lane.width_m]
#   requests: list of {time_s, request: left | right | cancel, after_learning: true | false}
#             (added to the configuration's schedule)
#   duration_s: optional; overrides sim.duration_s; [0.1, 86400]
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
