# End-to-end tests of the adpilot CLI: they run the real binary.
adpilot_add_test(test_cli test_cli.cpp)
add_dependencies(test_cli adpilot)
target_compile_definitions(test_cli PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>")
adpilot_add_test(test_cli_output_feedback test_cli_output_feedback.cpp)
add_dependencies(test_cli_output_feedback adpilot)
target_compile_definitions(test_cli_output_feedback PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>")
adpilot_add_test(test_cli_daemon test_cli_daemon.cpp)
add_dependencies(test_cli_daemon adpilot adpilotd)
target_compile_definitions(test_cli_daemon PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>"
                                                   ADPILOTD="$<TARGET_FILE:adpilotd>")
include(${CMAKE_CURRENT_SOURCE_DIR}/bench_daemon.cmake OPTIONAL)
