# Platoon follower (issue 7 item 5): functional core of the daemon's platoon mode.
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_LIST_DIR}/platoon.cpp)
