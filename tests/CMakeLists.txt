# Catch2 v2 (header-only target, our own main: the packaged Catch2WithMain is architecture-specific).
find_package(Catch2 2 QUIET CONFIG)
if(NOT Catch2_FOUND)
  message(FATAL_ERROR "Catch2 v2 not found: install the 'catch2' package (Debian/Ubuntu >= 22.04); "
                      "on Ubuntu 20.04 build Catch2 v2.13 from source once, see README.")
endif()
include(Catch)

# Extra compile options for the test code only (not the layers under test). tools/run-tests
# gives -O0 in the sanitizer build: the tests' own code (Catch2's assertion machinery, the
# known-answer computations) then compiles in half the time, while the layers keep -O1.
set(ADPILOT_TEST_COMPILE_OPTIONS "" CACHE STRING "Extra compile options of the test code")

# Shared test support: the main, helpers, and the heap-allocation counter (adpilot_alloc).
add_library(adpilot_test_support STATIC support/test_main.cpp)
target_compile_options(adpilot_test_support PRIVATE ${ADPILOT_TEST_COMPILE_OPTIONS})
target_include_directories(adpilot_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(adpilot_test_support PUBLIC Catch2::Catch2 adpilot_alloc)
adpilot_set_warnings(adpilot_test_support)

# adpilot_add_test(<name> LAYERS <layers...> SOURCES <files...>): one executable, each Catch2
# case a ctest test. It links the layers it tests and those it takes known answers from, nothing
# else (an include of another layer does not compile).
function(adpilot_add_test name)
  cmake_parse_arguments(T "" "" "LAYERS;SOURCES" ${ARGN})
  if(NOT T_LAYERS OR NOT T_SOURCES OR T_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "adpilot_add_test(${name} LAYERS ... SOURCES ...)")
  endif()
  add_executable(${name} ${T_SOURCES})
  # One translation unit per test executable: Catch2's and Eigen's headers are parsed, and the
  # Eigen templates the files share instantiated, once (a quarter of the test code's compile
  # time). File-local names must therefore differ between a target's files.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON)
  target_compile_options(${name} PRIVATE ${ADPILOT_TEST_COMPILE_OPTIONS})
  target_link_libraries(${name} PRIVATE adpilot_test_support)
  foreach(layer IN LISTS T_LAYERS)
    target_link_libraries(${name} PRIVATE adpilot_${layer})
  endforeach()
  target_compile_definitions(${name} PRIVATE
    ADPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ADPILOT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  adpilot_set_warnings(${name})
  # --warn NoTests: a ctest entry whose name selects no test case fails instead of passing
  # with "No tests ran" (a ';' in a TEST_CASE name splits it into two such entries: keep ';'
  # out of test names).
  catch_discover_tests(${name} TEST_PREFIX "${name}: " EXTRA_ARGS --warn NoTests
                       PROPERTIES TIMEOUT 300)
endfunction()

# tests/<layer> mirrors src/<layer>; apps holds the end-to-end tests of the two executables,
# fuzz the fuzz harnesses' replay tests, architecture the layer-rule check.
foreach(dir alloc math model adp ident follow safety estimation actuation control hal drivers telemetry runtime
            sim experiments apps fuzz architecture)
  add_subdirectory(${dir})
endforeach()
