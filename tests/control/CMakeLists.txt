# The control layer: the gain schedule alone, and the controller's tick on the shipped simulator configuration (read through
# runtime's loader, which is what the daemon hands the controller).
adpilot_add_test(test_controller LAYERS control runtime SOURCES test_controller.cpp)
adpilot_add_test(test_gain_schedule LAYERS control SOURCES test_gain_schedule.cpp)
adpilot_add_test(test_operator_rules LAYERS control SOURCES test_operator_rules.cpp)
adpilot_add_test(test_bin_learning LAYERS control runtime SOURCES test_bin_learning.cpp)
adpilot_add_test(test_window_recorder LAYERS control SOURCES test_window_recorder.cpp)
adpilot_add_test(test_gain_trial LAYERS control SOURCES test_gain_trial.cpp)
