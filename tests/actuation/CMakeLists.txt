# test_actuation: driving types (Table 1), calibration maps, limits, ESC reverse sequence.
adpilot_add_test(test_actuation ${CMAKE_CURRENT_SOURCE_DIR}/actuator_test.cpp)
