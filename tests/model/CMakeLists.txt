adpilot_add_test(test_model test_lateral.cpp test_single_track.cpp)
