# test_follow: geometry (39)-(43), basis functions and paths. The closed-loop scenarios of
# Algorithm 6 and the friction re-learning of Fig. 29 are tests/experiments.
adpilot_add_test(test_follow LAYERS follow SOURCES test_geometry.cpp)
# The daemon's platoon follower.
adpilot_add_test(test_platoon LAYERS follow SOURCES test_platoon.cpp)
