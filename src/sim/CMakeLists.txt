target_sources(adpilot_core PRIVATE lane_change.cpp vehicle.cpp marvelmind_encoder.cpp)
