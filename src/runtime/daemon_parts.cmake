# The daemon's loop timer, real-time set-up and gain store (issue 5 items 2 and 5).
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/loop_timer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/realtime.cpp
  ${CMAKE_CURRENT_LIST_DIR}/gain_store.cpp
  ${CMAKE_CURRENT_LIST_DIR}/device_clock.cpp)
# The simulator's bridge (issue 5 item 8).
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_LIST_DIR}/sim_bridge.cpp)
