# The daemon's functional core and its shell (issue 5): controller, daemon loop, bridges.
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/controller.cpp)
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/daemon.cpp)
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/hardware_bridge.cpp)
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/sim_run.cpp)
