target_sources(adpilot_core PRIVATE yaml_reader.cpp sim_config.cpp sample_csv.cpp)
