# Scenario for the daemon's simulator: a lane change that must be aborted. As
# learn_and_change.yaml (learn 100 samples at 0.3 m/s in lane 0, ask for lane 1 two seconds after
# the first learned gain), but the follower in the target lane is only 1.5 m behind and speeds up
# once the ego has started to move across. Format: see learn_and_change.yaml.
#
# Geometry by hand (S = L + h·v with L = safety.gap.standstill_m = 0.5 m, h = headway_s = 0.5 s;
# gap g = s_ego - s_FT between the two cars' hedgehogs; start_margin_m = 0.05 m):
# - Before the change both drive at 0.3 m/s. If the ego held 0.3 m/s from t = 0, g = 1.5 m;
#   the ESC's 1 s arming and the 0.2 s speed lag put the ego ~0.36 m behind that, so
#   g0 ≈ 1.14 .. 1.5 m, constant while both cruise. S_FT(0.3) = 0.5 + 0.5·0.3 = 0.65 m, so the
#   margin at the request is g0 - S_FT ≈ 0.49 .. 0.85 m >= 0.05 m: the change is accepted.
# - Trigger: the follower's clock starts when the ego is 0.05 m off lane 0's centre line (early
#   in the change, which moves 0.3 m sideways). Its speed ramps 0.3 → 0.9 m/s over 0.5 s
#   (1.2 m/s²), then holds 0.9 m/s. Times τ below are after the trigger; the ego keeps 0.3 m/s.
#   Ramp (τ <= 0.5 s): v_FT = 0.3 + 1.2τ, closing speed 1.2τ, g = g0 - 0.6τ², S_FT = 0.65 + 0.6τ.
#     g0 = 1.14: g = S at 0.6τ² + 0.6τ - 0.49 = 0 → τ = 0.53 s (just after the ramp; then
#                g(0.5) = 0.99 m vs S = 0.95 m, closing at 0.6 m/s → violated at τ = 0.57 s).
#     g0 = 1.50: g(0.5) = 1.35 m vs S = 0.95 m; closing at 0.6 m/s → violated at
#                τ = 0.5 + 0.40/0.6 = 1.17 s.
#   So (4)'s S_FT inequality fails 0.57 .. 1.17 s after the trigger, while the ego is still
#   crossing (a change takes seconds plus the 0.5 s dwell), and the manoeuvre aborts (ABORT_FT_GAP)
#   back to lane 0. The follower then passes in lane 1 (it is 0.6 m/s faster); the leader 20 m
#   ahead in lane 0 keeps TP = x_LC - S_LC far ahead.
neighbours:
  - id: 2                      # leader in the origin lane: 20 m ahead, same speed (LC)
    lane: 0
    start_position_m: 20.0
    speed_profile: [[0.0, 0.3]]
  - id: 3                      # follower in the target lane: 1.5 m behind (FT), speeds up
    lane: 1
    start_position_m: -1.5
    speed_profile: [[0.0, 0.3], [0.5, 0.9]]
    trigger_lateral_offset_m: 0.05
requests:
  - time_s: 2.0
    request: left
    after_learning: true
duration_s: 25.0
