# The sim layer: the simulated car, the Marvelmind encoder, the bridge, and the daemon against
# the simulated car.
adpilot_add_test(test_sim LAYERS sim
  SOURCES test_vehicle.cpp test_marvelmind_encoder.cpp test_sim_bridge.cpp test_plant_effects.cpp
          test_sensor_effects.cpp test_sim_effects_bridge.cpp)
# The daemon against the simulated car; its process test runs adpilotd itself.
adpilot_add_test(test_daemon_sim LAYERS sim SOURCES test_daemon_sim.cpp)
add_dependencies(test_daemon_sim adpilotd)
