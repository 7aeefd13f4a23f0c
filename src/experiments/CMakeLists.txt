# experiments: the offline studies of the `adpilot` CLI, each a whole simulated experiment of the
# report: the lane change with data-driven learning (`adpilot sim lane-change`), and the
# car-following closed loop of §2.5 (Algorithm 6, friction re-learning of Fig. 29,
# `adpilot follow`). Nothing below it includes it; adpilotd does not link it.
adpilot_add_layer(experiments
  SOURCES follow_simulation.cpp lane_change.cpp lane_change_config.cpp
  LAYERS math model adp ident follow safety estimation actuation control hal drivers telemetry runtime
         sim
  NOT_IN_CORE)
