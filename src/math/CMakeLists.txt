target_sources(adpilot_core PRIVATE lqr.cpp state_reconstruction.cpp)
