adpilot_add_test(test_daemon_parts test_loop_timer.cpp test_realtime.cpp test_gain_store.cpp
                                   test_gain_store_files.cpp test_device_clock.cpp)
adpilot_add_test(test_controller test_controller.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/systemd.cmake OPTIONAL)
# The daemon against the simulated car (issue 5 item 9); the process test runs adpilotd itself.
adpilot_add_test(test_daemon_sim test_daemon_sim.cpp)
add_dependencies(test_daemon_sim adpilotd)
# The platoon follower (issue 7 item 5), owned by its own file.
include(${CMAKE_CURRENT_SOURCE_DIR}/platoon.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/stop_path.cmake)
