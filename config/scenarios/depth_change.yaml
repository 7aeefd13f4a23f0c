# Depth-camera lane change (the report's Fig. 16): learn at 0.3 m/s in lane 0, then an obstacle
# in lane 0 comes within depth.obstacle_centre_m (1 m) while the left lane is clear (> 1.5 m):
# the daemon requests the change itself and follows lane 1. The two far neighbours keep the
# neighbour list fresh (a stale list makes the gap checker refuse every change).
#   neighbours / requests / duration_s: as in learn_and_change.yaml
#   obstacles: list of {lane [0, lane.count-1], position_m (along-road s of its rear face)}
neighbours:
  - id: 2                      # leader in the origin lane, far ahead (beyond the obstacle)
    lane: 0
    start_position_m: 20.0
    speed_profile: [[0.0, 0.3]]
  - id: 3                      # follower in the target lane, far behind
    lane: 1
    start_position_m: -20.0
    speed_profile: [[0.0, 0.3]]
obstacles:
  - lane: 0
    position_m: 5.0            # reached (1 m ahead) at about t = 14.6 s, after the learning
duration_s: 37.0
