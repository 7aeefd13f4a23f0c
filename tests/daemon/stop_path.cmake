# The stop path (issue 13 items 5, 6, 10 and the `adpilot pwm` device line of item 11): the
# tolerant neutral configuration, the fatal-signal neutral handler, the PCA9685 lock, and the
# real adpilotd / adpilot processes under signals and a held lock.
adpilot_add_test(test_stop_path
  ${CMAKE_CURRENT_LIST_DIR}/test_stop_path_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_fatal_neutral.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_device_lock.cpp
  ${CMAKE_CURRENT_LIST_DIR}/test_stop_path_processes.cpp)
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
