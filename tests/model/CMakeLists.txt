adpilot_add_test(test_model test_lateral.cpp)
