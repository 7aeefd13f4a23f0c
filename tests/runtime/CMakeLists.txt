# The runtime layer: configuration files, the gain file, loop timer, real-time set-up, device
# clock, the controller, systemd notifications, the stop path, the install tree.
adpilot_add_test(test_runtime LAYERS runtime
                 SOURCES test_sample_csv.cpp test_daemon_config.cpp test_yaml_reader.cpp
                         test_raw_window_file.cpp test_sim_effects_config.cpp)
adpilot_add_test(test_daemon_parts LAYERS runtime
  SOURCES test_daemon_events.cpp test_loop_timer.cpp test_realtime.cpp test_gain_store.cpp test_gain_store_files.cpp
          test_device_clock.cpp test_fix_sync.cpp)

# systemd: the notifier, and the install tree of cmake/install.cmake (check_install.sh).
adpilot_add_test(test_systemd_notify LAYERS runtime SOURCES test_systemd_notify.cpp)

# The car's log for the journal: priorities, $JOURNAL_STREAM, the asynchronous writer.
adpilot_add_test(test_journal_log LAYERS runtime SOURCES test_journal_log.cpp)

# The I/O seam: the input and output stages (the simulator's Marvelmind encoder makes the frames).
adpilot_add_test(test_io_stages LAYERS runtime sim SOURCES test_io_stages.cpp)
add_test(NAME check_install
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh "${PROJECT_BINARY_DIR}"
                 "${PROJECT_SOURCE_DIR}" $<TARGET_FILE:adpilot> $<TARGET_FILE:adpilotd>)
set_tests_properties(check_install PROPERTIES TIMEOUT 120)

# The stop path: the tolerant neutral configuration, the fatal-signal neutral handler, the
# PCA9685 lock, and the real adpilotd / adpilot processes under signals and a held lock.
adpilot_add_test(test_stop_path LAYERS runtime
  SOURCES test_stop_path_config.cpp test_fatal_neutral.cpp test_device_lock.cpp
          test_stop_path_processes.cpp)
add_dependencies(test_stop_path adpilot adpilotd)
target_compile_definitions(test_stop_path PRIVATE ADPILOT_CLI="$<TARGET_FILE:adpilot>"
                                                  ADPILOTD="$<TARGET_FILE:adpilotd>")
# The LD_PRELOAD i2c-dev shim (a plain file acts as /dev/i2c-N with a PCA9685 register model), for
# the tests of the real binaries' I2C path. Not in sanitizer builds: a preloaded library would come
# before the sanitizer runtime, which refuses to start then.
if(NOT ADPILOT_SANITIZE)
  add_library(adpilot_i2c_shim MODULE ${PROJECT_SOURCE_DIR}/tests/support/i2c_shim.cpp)
  target_link_libraries(adpilot_i2c_shim PRIVATE ${CMAKE_DL_LIBS})
  adpilot_set_warnings(adpilot_i2c_shim)
  add_dependencies(test_stop_path adpilot_i2c_shim)
  target_compile_definitions(test_stop_path PRIVATE
    ADPILOT_I2C_SHIM="$<TARGET_FILE:adpilot_i2c_shim>")
endif()
