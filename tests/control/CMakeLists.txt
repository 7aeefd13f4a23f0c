# The control layer: the controller's tick on the shipped simulator configuration (read through
# runtime's loader, which is what the daemon hands the controller).
adpilot_add_test(test_controller LAYERS control runtime SOURCES test_controller.cpp)
