# Depth-camera emergency stop (the report's Fig. 17): as depth_change.yaml, but a second
# obstacle sits in the new lane: once the car is in lane 1 and it comes within
# depth.emergency_centre_m (1 m), the daemon stops (driving type 0, neutral) and stays stopped
# until an ENGAGE.
neighbours:
  - id: 2
    lane: 0
    start_position_m: 20.0
    speed_profile: [[0.0, 0.3]]
  - id: 3
    lane: 1
    start_position_m: -20.0
    speed_profile: [[0.0, 0.3]]
obstacles:
  - lane: 0
    position_m: 5.0
  - lane: 1
    position_m: 8.0
duration_s: 35.0
