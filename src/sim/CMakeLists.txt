# sim: the simulated car and the bridge adpilotd --sim runs against (plant, Marvelmind byte
# encoder into a pty, PWM read back from the mock PCA9685, scripted neighbours), the simulation
# run, and the offline lane-change experiment of `adpilot sim`. May use every layer.
adpilot_add_layer(sim
  SOURCES bridge.cpp lane_change.cpp lane_change_config.cpp marvelmind_encoder.cpp run.cpp
          vehicle.cpp
  LAYERS math model adp ident follow safety estimation actuation control hal drivers telemetry runtime)
