# runtime: configuration files, loop timer, real-time set-up, systemd notifications, the gain
# file, the daemon loop around control::Controller and the hardware bridge, the stop path.
# Everything below it, never sim.
# libsystemd through pkg-config (libsystemd-dev, tools/deps/systemd.txt; 252 on Debian 12, 245 on
# Ubuntu 20.04).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD QUIET IMPORTED_TARGET GLOBAL libsystemd)
if(NOT SYSTEMD_FOUND)
  message(FATAL_ERROR "libsystemd not found through pkg-config: install libsystemd-dev "
                      "(tools/deps/systemd.txt)")
endif()
adpilot_add_layer(runtime
  SOURCES bounded_read.cpp config_describe.cpp config_control.cpp config_hardware.cpp config_io.cpp config_scenario.cpp
          config_sim_effects.cpp daemon.cpp
          daemon_events.cpp daemon_telemetry.cpp daemon_windows.cpp input_stage.cpp output_stage.cpp
          daemon_config.cpp device_clock.cpp fatal_neutral.cpp
          gain_file_format.cpp gain_store.cpp hardware_bridge.cpp fix_sync.cpp loop_timer.cpp raw_window_file.cpp realtime.cpp
          journal_log.cpp log_priority.cpp sample_csv.cpp
          stop_path_config.cpp systemd_notify.cpp yaml_reader.cpp
  LAYERS math model adp ident follow safety estimation actuation control hal drivers telemetry
  LIBS yaml-cpp Threads::Threads
  # PRIVATE: no systemd header appears in a public header (a static library still passes the
  # link dependency on to its users).
  PRIVATE_LIBS PkgConfig::SYSTEMD spdlog::spdlog)
# The software version recorded in the raw learning windows (daemon_windows.cpp).
target_compile_definitions(adpilot_runtime PRIVATE ADPILOT_VERSION="${PROJECT_VERSION}")
