# adpilot bench-daemon end to end (runs the real binary ~1 s per configuration; no timing checks).
# Included from tests/apps/CMakeLists.txt.
adpilot_add_test(test_bench_daemon test_bench_daemon.cpp)
add_dependencies(test_bench_daemon adpilot)
target_compile_definitions(test_bench_daemon PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>")
