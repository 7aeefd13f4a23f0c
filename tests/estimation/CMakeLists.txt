adpilot_add_test(test_estimation LAYERS estimation SOURCES test_pose_filter.cpp)
# The observer on an identified model against a simulated plant of eqs. (1)-(2) (the model layer
# gives the plant).
adpilot_add_test(test_lateral_observer LAYERS estimation model SOURCES test_lateral_observer.cpp)
