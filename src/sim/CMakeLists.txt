# sim: the simulated car and the bridge adpilotd --sim runs against (plant, Marvelmind byte
# encoder into a pty, PWM read back from the mock PCA9685, scripted neighbours) and the
# simulation run. May use every layer below it.
adpilot_add_layer(sim
  SOURCES bridge.cpp bridge_effects.cpp bridge_world.cpp effects.cpp marvelmind_encoder.cpp run.cpp
          vehicle.cpp vehicle_effects.cpp
  LAYERS math model adp ident follow safety estimation actuation control hal drivers telemetry runtime)
