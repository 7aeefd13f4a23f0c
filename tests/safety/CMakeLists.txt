# test_safety: inequalities (4), staleness, slot classification and every manoeuvre transition;
# neighbour tracks; plausibility of position fixes.
adpilot_add_test(test_safety ${CMAKE_CURRENT_SOURCE_DIR}/gap_checker_test.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/manoeuvre_test.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/neighbour_tracks_test.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/fix_plausibility_test.cpp)
