adpilot_add_test(test_sim test_lane_change.cpp)
