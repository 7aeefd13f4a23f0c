# The layers of docs/architecture.md as one static library each, adpilot_<layer>.
#
# A layer's headers are reachable only through the include root of its own library: every
# layer gets a directory <build>/layers/<layer>/ holding one symbolic link,
# adpilot/<layer> -> include/adpilot/<layer>, and that directory is a PUBLIC include path of
# adpilot_<layer> alone. A library sees the headers of the layers it links (transitively) and no
# others, so `#include "adpilot/hal/i2c_bus.hpp"` in src/math/ fails to compile ("No such file"):
# the build states the layer rules. tests/architecture (a ctest test) checks the same rules on
# the include lines against the table in docs/architecture.md, as a second guard that also
# covers system headers (no OS, LCM or file headers in the pure layers).
#
#   adpilot_add_layer(<layer>
#     SOURCES <files...>          the layer's sources (src/<layer>/...)
#     LAYERS <layers...>          layers it may include (their libraries are linked PUBLIC)
#     LIBS <targets...>           external libraries its public headers need (linked PUBLIC)
#     PRIVATE_LIBS <targets...>   external libraries only its sources need
#     [NOT_IN_CORE])              not linked into adpilot::core (the allocation counter, the
#                                 offline experiments: the adpilot CLI links them by name)
function(adpilot_add_layer layer)
  cmake_parse_arguments(L "NOT_IN_CORE" "" "SOURCES;LAYERS;LIBS;PRIVATE_LIBS" ${ARGN})
  set(root "${PROJECT_BINARY_DIR}/layers/${layer}")
  file(MAKE_DIRECTORY "${root}/adpilot")
  if(NOT EXISTS "${root}/adpilot/${layer}")
    file(CREATE_LINK "${PROJECT_SOURCE_DIR}/include/adpilot/${layer}" "${root}/adpilot/${layer}"
         SYMBOLIC)
  endif()
  add_library(adpilot_${layer} STATIC ${L_SOURCES})
  add_library(adpilot::${layer} ALIAS adpilot_${layer})
  target_include_directories(adpilot_${layer} PUBLIC $<BUILD_INTERFACE:${root}>)
  set(deps)
  foreach(dep IN LISTS L_LAYERS)
    if(NOT TARGET adpilot_${dep})
      message(FATAL_ERROR "layer ${layer} depends on ${dep}, which is not defined before it "
                          "(order of src/CMakeLists.txt)")
    endif()
    list(APPEND deps adpilot_${dep})
  endforeach()
  target_link_libraries(adpilot_${layer} PUBLIC ${deps} ${L_LIBS} PRIVATE ${L_PRIVATE_LIBS})
  # The external libraries of all layers, for builds that compile a chosen subset of the
  # layers' sources (tests/fuzz: the libFuzzer targets' support code).
  set_property(GLOBAL APPEND PROPERTY ADPILOT_EXTERNAL_LIBS ${L_LIBS} ${L_PRIVATE_LIBS})
  adpilot_set_warnings(adpilot_${layer})
  if(NOT L_NOT_IN_CORE)
    set_property(GLOBAL APPEND PROPERTY ADPILOT_LAYERS ${layer})
  endif()
endfunction()
