target_sources(adpilot_core PRIVATE raw_window.cpp output_error.cpp window_learning.cpp)
