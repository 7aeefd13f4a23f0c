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

# The include roots of `layer` and of those below it (cmake/layers.cmake), and lcm-gen's headers
# (SYSTEM, as for adpilot_telemetry: our warning flags are not for its code).
function(adpilot_fuzz_layer_headers target layer)
  target_include_directories(${target} PRIVATE
    $<TARGET_PROPERTY:adpilot_${layer},INTERFACE_INCLUDE_DIRECTORIES>)
  target_include_directories(${target} SYSTEM PRIVATE
                             ${PROJECT_BINARY_DIR}/src/telemetry/lcmtypes/cpp)
  add_dependencies(${target} adpilot_lcmtypes_gen)
endfunction()

# adpilot_add_fuzz(<name> HARNESS <file> SOURCES <code under test...> LAYER <layer>
#                  [SUPPORT <sources...>])
# LAYER: the layer the code under test belongs to (its headers, and what the replay links).
# SUPPORT: the other sources the code under test calls, compiled without the fuzzer's
# instrumentation into a support library of the libFuzzer target. Named one by one rather than
# linking the layer libraries, so that the fuzz build compiles about a fifth of the code base
# (not the learners and the car-following solver); a source missing here is a link error that
# names the undefined symbol.
function(adpilot_add_fuzz name)
  cmake_parse_arguments(F "" "HARNESS;LAYER" "SOURCES;SUPPORT" ${ARGN})
  add_executable(${name}_replay ${adpilot_fuzz_dir}/fuzz_replay.cpp ${F_HARNESS})
  target_include_directories(${name}_replay PRIVATE ${adpilot_fuzz_dir})
  target_link_libraries(${name}_replay PRIVATE adpilot_${F_LAYER})
  adpilot_set_warnings(${name}_replay)
  add_test(NAME test_fuzz_${name}_replay
           COMMAND ${name}_replay ${adpilot_fuzz_dir}/corpus/${name})
  set_tests_properties(test_fuzz_${name}_replay PROPERTIES TIMEOUT 120)

  if(CMAKE_CXX_COMPILER_ID MATCHES Clang)
    add_executable(fuzz_${name} ${F_HARNESS} ${F_SOURCES})
    adpilot_fuzz_layer_headers(fuzz_${name} ${F_LAYER})
    target_include_directories(fuzz_${name} PRIVATE ${adpilot_fuzz_dir})
    target_compile_options(fuzz_${name} PRIVATE ${adpilot_fuzz_flags})
    target_link_libraries(fuzz_${name} PRIVATE ${adpilot_fuzz_flags})
    if(F_SUPPORT)
      add_library(fuzz_${name}_support STATIC ${F_SUPPORT})
      adpilot_fuzz_layer_headers(fuzz_${name}_support ${F_LAYER})
      get_property(externals GLOBAL PROPERTY ADPILOT_EXTERNAL_LIBS)
      list(REMOVE_DUPLICATES externals)
      target_link_libraries(fuzz_${name}_support PUBLIC ${externals})
      adpilot_set_warnings(fuzz_${name}_support)
      target_link_libraries(fuzz_${name} PRIVATE fuzz_${name}_support)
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
                 SOURCES ${adpilot_src}/runtime/gain_file_format.cpp
                         ${adpilot_src}/runtime/gain_store.cpp
                         ${adpilot_src}/runtime/bounded_read.cpp
                         ${adpilot_src}/control/gain_schedule.cpp LAYER runtime)
set(adpilot_yaml_sources runtime/yaml_reader.cpp runtime/bounded_read.cpp runtime/daemon_config.cpp
    runtime/config_hardware.cpp runtime/config_control.cpp runtime/config_io.cpp
    runtime/config_scenario.cpp runtime/config_sim_effects.cpp runtime/config_describe.cpp)
set(adpilot_yaml_support runtime/gain_file_format.cpp runtime/gain_store.cpp control/config.cpp control/gain_schedule.cpp
    adp/exploration.cpp adp/initial_gain.cpp adp/output_feedback_design.cpp math/lqr.cpp math/state_reconstruction.cpp
    model/lateral.cpp follow/basis.cpp follow/controller.cpp follow/feedforward.cpp
    follow/geometry.cpp follow/platoon.cpp safety/fix_plausibility.cpp safety/gap_checker.cpp
    safety/manoeuvre.cpp estimation/pose_filter.cpp actuation/actuator.cpp hal/i2c_bus.cpp
    hal/joystick.cpp drivers/pca9685.cpp telemetry/config.cpp ident/output_error_window.cpp
    runtime/log_priority.cpp)
list(TRANSFORM adpilot_yaml_sources PREPEND ${adpilot_src}/)
list(TRANSFORM adpilot_yaml_support PREPEND ${adpilot_src}/)
adpilot_add_fuzz(yaml_config HARNESS ${adpilot_fuzz_dir}/yaml_config_fuzz.cpp
                 SOURCES ${adpilot_yaml_sources} LAYER runtime SUPPORT ${adpilot_yaml_support})

# The seed generator, and the check that the committed seeds are its output.
add_executable(fuzz_make_corpus ${adpilot_fuzz_dir}/make_corpus.cpp)
target_include_directories(fuzz_make_corpus PRIVATE ${adpilot_fuzz_dir})
target_link_libraries(fuzz_make_corpus PRIVATE adpilot_runtime)
adpilot_set_warnings(fuzz_make_corpus)
add_test(NAME test_fuzz_corpus_is_generated
         COMMAND fuzz_make_corpus --check ${PROJECT_SOURCE_DIR} ${adpilot_fuzz_dir}/corpus)
