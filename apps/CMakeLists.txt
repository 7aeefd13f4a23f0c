# apps/: argument parsing only; everything else lives in adpilot_core.
# The adpilot CLI: one file per subcommand, apps/adpilot/cmd_<name>.cpp, each registering itself
# with the command table (apps/adpilot/command.hpp).
file(GLOB ADPILOT_CLI_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/adpilot/cmd_*.cpp)
add_executable(adpilot adpilot/main.cpp adpilot/command.cpp adpilot/args.cpp adpilot/stop_signal.cpp
                       adpilot/pwm_report.cpp adpilot/follow_scenarios.cpp
                       ${ADPILOT_CLI_COMMANDS})
target_include_directories(adpilot PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# adpilot_alloc: the allocation counter of bench-daemon (a replaced global operator new);
# adpilot_experiments: the offline studies of `adpilot sim` and `adpilot follow` (adpilotd
# links neither).
target_link_libraries(adpilot PRIVATE adpilot::core adpilot_experiments adpilot_alloc)
adpilot_set_warnings(adpilot)

# adpilotd: the daemon (car and --sim).
add_executable(adpilotd adpilotd/main.cpp adpilot/args.cpp)
target_include_directories(adpilotd PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adpilotd PRIVATE adpilot::core)
adpilot_set_warnings(adpilotd)
# --version of both programs (apps/adpilot/args.cpp).
foreach(program adpilot adpilotd)
  target_compile_definitions(${program} PRIVATE ADPILOT_VERSION="${PROJECT_VERSION}")
endforeach()
