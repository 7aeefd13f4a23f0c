adpilot_add_test(test_math test_kronecker.cpp test_lqr.cpp)
