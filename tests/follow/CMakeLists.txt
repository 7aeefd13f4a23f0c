# test_follow: geometry (39)-(43), basis functions, paths, phase-one feedforward, phase-two policy
# iteration, the closed-loop scenarios of Algorithm 6 and the friction re-learning of Fig. 29.
adpilot_add_test(test_follow ${CMAKE_CURRENT_SOURCE_DIR}/test_geometry.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/test_learning.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/test_friction.cpp)
