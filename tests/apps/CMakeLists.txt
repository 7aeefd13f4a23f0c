# End-to-end tests of the adpilot CLI and adpilotd: they run the real binaries, and take known
# answers from the layers they link.
adpilot_add_test(test_cli LAYERS experiments SOURCES test_cli.cpp)
add_dependencies(test_cli adpilot)
target_compile_definitions(test_cli PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>"
                                            ADPILOT_EXPECTED_VERSION="${PROJECT_VERSION}")
adpilot_add_test(test_cli_output_feedback LAYERS experiments SOURCES test_cli_output_feedback.cpp)
add_dependencies(test_cli_output_feedback adpilot)
target_compile_definitions(test_cli_output_feedback PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>")
adpilot_add_test(test_cli_daemon LAYERS runtime SOURCES test_cli_daemon.cpp)
add_dependencies(test_cli_daemon adpilot adpilotd)
target_compile_definitions(test_cli_daemon PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>"
                                                   ADPILOTD="$<TARGET_FILE:adpilotd>"
                                                   ADPILOT_EXPECTED_VERSION="${PROJECT_VERSION}")
# adpilot bench-daemon end to end (runs the real binary ~1 s per configuration; no timing checks).
adpilot_add_test(test_bench_daemon LAYERS runtime SOURCES test_bench_daemon.cpp)
add_dependencies(test_bench_daemon adpilot)
target_compile_definitions(test_bench_daemon PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>")
# The tools' --help and --version (shell scripts: no build needed).
add_test(NAME test_tools_help_and_version
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DVERSION=${PROJECT_VERSION}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_tools.cmake)
