target_sources(adpilot_core PRIVATE lane_change.cpp)
