# The experiments layer: the offline lane-change experiment and its configuration; the
# car-following closed loop (phase-one feedforward, phase-two policy iteration, Algorithm 6's
# scenarios) and the friction re-learning of Fig. 29.
adpilot_add_test(test_experiments LAYERS experiments
  SOURCES test_lane_change.cpp test_lane_change_config.cpp test_follow_learning.cpp
          test_follow_friction.cpp test_learning_study.cpp)
