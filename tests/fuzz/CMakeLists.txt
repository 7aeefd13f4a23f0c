# Fuzz harnesses for the inbound LCM decoders + validators, the daemon's
# configuration loader and the gain-file loader; the Marvelmind parser's is in tests/drivers.
# Each harness is built twice:
#  - <name>_replay with any compiler, linked with the library of the layer under test: ctest runs every file of the
#    committed seed corpus corpus/<name>/ through the same LLVMFuzzerTestOneInput;
#  - fuzz_<name> with clang only: the libFuzzer target (tools/run-fuzz builds and runs them),
#    with the code under test compiled into it so that the fuzzing build instruments exactly
#    that code (as tests/drivers does for the Marvelmind parser).
# The seed corpus is the output of fuzz_make_corpus (make_corpus.cpp) plus regress-* inputs that
# fuzzing found; a test checks that the committed gen-* files are what the generator writes.
set(adpilot_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(adpilot_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
                       -fno-omit-frame-pointer)

# adpilot_add_fuzz(<name> HARNESS <file> SOURCES <code under test...> LAYER <layer> [CORE])
# LAYER: the layer the code under test belongs to (its headers, and what the replay links).
# CORE: the libFuzzer target also links that layer's library (for what the code under test
# calls); without it the target only needs the layer's and the generated LCM headers.
function(adpilot_add_fuzz name)
  cmake_parse_arguments(F "CORE" "HARNESS;LAYER" "SOURCES" ${ARGN})
  add_executable(${name}_replay ${adpilot_fuzz_dir}/fuzz_replay.cpp ${F_HARNESS})
  target_include_directories(${name}_replay PRIVATE ${adpilot_fuzz_dir})
  target_link_libraries(${name}_replay PRIVATE adpilot_${F_LAYER})
  adpilot_set_warnings(${name}_replay)
  add_test(NAME test_fuzz_${name}_replay
           COMMAND ${name}_replay ${adpilot_fuzz_dir}/corpus/${name})
  set_tests_properties(test_fuzz_${name}_replay PROPERTIES TIMEOUT 120)

  if(CMAKE_CXX_COMPILER_ID MATCHES Clang)
    add_executable(fuzz_${name} ${F_HARNESS} ${F_SOURCES})
    # The include roots of the layer and of those below it (cmake/layers.cmake).
    target_include_directories(fuzz_${name} PRIVATE ${adpilot_fuzz_dir}
      $<TARGET_PROPERTY:adpilot_${F_LAYER},INTERFACE_INCLUDE_DIRECTORIES>)
    # lcm-gen's headers: SYSTEM, as for adpilot_telemetry (our warning flags are not for its code).
    target_include_directories(fuzz_${name} SYSTEM PRIVATE
                               ${PROJECT_BINARY_DIR}/src/telemetry/lcmtypes/cpp)
    add_dependencies(fuzz_${name} adpilot_lcmtypes_gen)
    target_compile_options(fuzz_${name} PRIVATE ${adpilot_fuzz_flags})
    target_link_libraries(fuzz_${name} PRIVATE ${adpilot_fuzz_flags})
    if(F_CORE)
      target_link_libraries(fuzz_${name} PRIVATE adpilot_${F_LAYER})
    endif()
    adpilot_set_warnings(fuzz_${name})
  endif()
endfunction()

set(adpilot_src ${PROJECT_SOURCE_DIR}/src)
foreach(msg operator_command neighbours leader depth)
  adpilot_add_fuzz(lcm_${msg} HARNESS ${adpilot_fuzz_dir}/lcm_${msg}_fuzz.cpp
                   SOURCES ${adpilot_src}/telemetry/validate.cpp LAYER telemetry)
endforeach()
adpilot_add_fuzz(gain_file HARNESS ${adpilot_fuzz_dir}/gain_file_fuzz.cpp
                 SOURCES ${adpilot_src}/runtime/gain_store.cpp
                         ${adpilot_src}/control/gain_schedule.cpp LAYER runtime)
adpilot_add_fuzz(yaml_config HARNESS ${adpilot_fuzz_dir}/yaml_config_fuzz.cpp
                 SOURCES ${adpilot_src}/runtime/yaml_reader.cpp
                         ${adpilot_src}/runtime/daemon_config.cpp
                         ${adpilot_src}/runtime/config_hardware.cpp
                         ${adpilot_src}/runtime/config_control.cpp
                         ${adpilot_src}/runtime/config_io.cpp
                         ${adpilot_src}/runtime/config_scenario.cpp
                         ${adpilot_src}/runtime/config_describe.cpp LAYER runtime CORE)

# The seed generator, and the check that the committed seeds are its output.
add_executable(fuzz_make_corpus ${adpilot_fuzz_dir}/make_corpus.cpp)
target_include_directories(fuzz_make_corpus PRIVATE ${adpilot_fuzz_dir})
target_link_libraries(fuzz_make_corpus PRIVATE adpilot_runtime)
adpilot_set_warnings(fuzz_make_corpus)
add_test(NAME test_fuzz_corpus_is_generated
         COMMAND fuzz_make_corpus --check ${PROJECT_SOURCE_DIR} ${adpilot_fuzz_dir}/corpus)
