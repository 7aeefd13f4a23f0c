# safety: the gap checker of inequalities (4) and the lane-change manoeuvre state machine.
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/gap_checker.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/manoeuvre.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/fix_plausibility.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/neighbour_tracks.cpp)
