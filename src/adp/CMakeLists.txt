# adp: Algorithm 2 (full state) and Algorithm 4 (output feedback) learners, exploration signals.
adpilot_add_layer(adp
  SOURCES exploration.cpp state_feedback_learner.cpp state_feedback_learner_4x1.cpp
          state_feedback_learner_5x1.cpp initial_gain.cpp output_feedback_design.cpp output_feedback_learner.cpp
          output_feedback_learner_1x1.cpp
  LAYERS math)
