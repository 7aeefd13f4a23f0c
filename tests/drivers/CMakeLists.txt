# test_drivers: the Marvelmind parser and its CRC, the PCA9685 conversions and driver.
adpilot_add_test(test_drivers LAYERS drivers
  SOURCES test_crc16_modbus.cpp test_marvelmind.cpp test_pca9685_conversions.cpp
          test_pca9685_driver.cpp)

# The Marvelmind fuzz harness, built from the parser sources alone so that a fuzzing build
# instruments exactly the code under test.
set(ADPILOT_MARVELMIND_FUZZ_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/marvelmind_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/src/drivers/marvelmind.cpp
  ${PROJECT_SOURCE_DIR}/src/drivers/crc16_modbus.cpp)

# With any compiler: replay the committed seed corpus through the harness's checks (the replay
# driver every fuzz harness uses, tests/fuzz/fuzz_replay.cpp).
add_executable(marvelmind_fuzz_replay ${PROJECT_SOURCE_DIR}/tests/fuzz/fuzz_replay.cpp
                                      ${ADPILOT_MARVELMIND_FUZZ_SOURCES})
target_include_directories(marvelmind_fuzz_replay PRIVATE ${PROJECT_BINARY_DIR}/layers/drivers
                                                     ${PROJECT_BINARY_DIR}/layers/hal ${PROJECT_BINARY_DIR}/layers/math)
adpilot_set_warnings(marvelmind_fuzz_replay)
add_test(NAME test_drivers_marvelmind_fuzz_replay
         COMMAND marvelmind_fuzz_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus)

# The libFuzzer target: clang only (tools/run-fuzz builds and runs it).
if(CMAKE_CXX_COMPILER_ID MATCHES Clang)
  add_executable(fuzz_marvelmind ${ADPILOT_MARVELMIND_FUZZ_SOURCES})
  target_include_directories(fuzz_marvelmind PRIVATE ${PROJECT_BINARY_DIR}/layers/drivers
                                                ${PROJECT_BINARY_DIR}/layers/hal ${PROJECT_BINARY_DIR}/layers/math)
  target_compile_options(fuzz_marvelmind PRIVATE -fsanitize=fuzzer,address,undefined
                                                 -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_libraries(fuzz_marvelmind PRIVATE -fsanitize=fuzzer,address,undefined)
  adpilot_set_warnings(fuzz_marvelmind)
endif()

# End to end: adpilot gps --file --json on a generated capture with garbage and corrupted frames,
# through the project's Python (ADPILOT_PYTHON, top-level CMakeLists.txt).
if(ADPILOT_PYTHON)
  add_test(NAME test_drivers_gps_cli_decodes_capture
           COMMAND ${ADPILOT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/gps_cli_check.py
                   $<TARGET_FILE:adpilot> ${PROJECT_SOURCE_DIR}/tools/make_marvelmind_capture.py
                   ${CMAKE_CURRENT_BINARY_DIR}/gps_cli)
else()
  message(WARNING "skipped test_drivers_gps_cli_decodes_capture: no project Python")
endif()
