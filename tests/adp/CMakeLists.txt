adpilot_add_test(test_adp LAYERS adp model
                 SOURCES test_state_feedback_learner.cpp test_exploration.cpp test_initial_gain.cpp)
adpilot_add_test(test_adp_output_feedback LAYERS adp model
                 SOURCES test_output_feedback_learner.cpp)
