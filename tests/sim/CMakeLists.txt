adpilot_add_test(test_sim test_lane_change.cpp test_vehicle.cpp test_marvelmind_encoder.cpp
                 test_sim_bridge.cpp)
