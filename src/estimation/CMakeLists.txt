target_sources(adpilot_core PRIVATE pose_filter.cpp)
