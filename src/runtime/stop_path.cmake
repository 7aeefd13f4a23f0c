# The stop path (issue 13 items 5 and 6): the stop path's tolerant configuration reader and the
# fatal-signal neutral handler.
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/stop_path_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/fatal_neutral.cpp)
