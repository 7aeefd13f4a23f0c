# control: the daemon's functional core — the controller of one tick (estimate, gap checker and
# manoeuvre, u = −K(speed)·x with learning per speed bin, actuation), its configuration and the
# in-memory gain schedule, the operator rules (engagement), the depth rules and
# the per-bin learning unit. Pure: no OS, no I/O, no clock.
adpilot_add_layer(control
  SOURCES bin_learning.cpp config.cpp controller.cpp controller_learning.cpp depth_rules.cpp gain_trial.cpp
          engagement.cpp gain_schedule.cpp window_recorder.cpp
  LAYERS math model adp follow safety estimation actuation)
