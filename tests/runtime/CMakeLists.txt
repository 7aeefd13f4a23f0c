adpilot_add_test(test_runtime test_sample_csv.cpp test_sim_config.cpp test_daemon_config.cpp
                 test_yaml_reader.cpp)
