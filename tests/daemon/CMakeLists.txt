adpilot_add_test(test_daemon_parts test_loop_timer.cpp test_realtime.cpp test_gain_store.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/systemd.cmake OPTIONAL)
