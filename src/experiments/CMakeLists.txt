# experiments: the offline studies of the `adpilot` CLI: the lane change with data-driven
# learning (`adpilot sim lane-change`), the car-following closed loop of §2.5 (Algorithm 6,
# friction re-learning of Fig. 29, `adpilot follow`), and the daemon benchmark against its bench
# bridge (`adpilot bench-daemon`; it counts allocations, hence alloc). Nothing below it includes
# it; adpilotd does not link it.
adpilot_add_layer(experiments
  SOURCES bench_daemon.cpp follow_runs.cpp follow_simulation.cpp lane_change.cpp learning_study.cpp
          lane_change_config.cpp
  LAYERS alloc math model adp ident follow safety estimation actuation control hal drivers telemetry
         runtime sim
  NOT_IN_CORE)
