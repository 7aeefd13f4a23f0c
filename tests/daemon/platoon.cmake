# Platoon follower tests (issue 7 item 5).
adpilot_add_test(test_platoon test_platoon.cpp)
