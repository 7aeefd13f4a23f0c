# test_safety: inequalities (4), staleness, slot classification and every manoeuvre transition.
adpilot_add_test(test_safety ${CMAKE_CURRENT_SOURCE_DIR}/gap_checker_test.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/manoeuvre_test.cpp)
