# actuation: Table 1 driving types, steering / ESC calibration maps, limits, neutral values.
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/actuator.cpp)
