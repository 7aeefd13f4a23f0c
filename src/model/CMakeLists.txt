target_sources(adpilot_core PRIVATE lateral.cpp single_track.cpp)
