# The layer rules of docs/architecture.md, checked on the include lines (the second guard; the
# first is the build itself, cmake/layers.cmake). Run as
#   cmake -DROOT=<source dir> -P tests/architecture/check_layers.cmake
# It reads the table of docs/architecture.md's "Layers" section: one row per layer,
#   | `layer` | library | holds | may include |
# where the last column names the layers it may include in backticks and says "OS headers" when
# it may include operating-system, device, LCM or file headers. Then, for every file under
# include/adpilot/<layer>/ and src/<layer>/, it checks
#  - each #include "adpilot/<other>/..." names the layer itself or one it may include;
#  - each #include "adpilot/<type>_t.hpp" (the LCM types generated from src/telemetry/lcm) is in
#    telemetry or in a layer that may include telemetry;
#  - a layer without "OS headers" includes none of the system headers listed below;
#  - every folder of src/ and include/adpilot/ is a layer of the table.
# Prints FILE:LINE: what for each violation and fails when there is one.
cmake_minimum_required(VERSION 3.16)
if(NOT ROOT)
  message(FATAL_ERROR "usage: cmake -DROOT=<source dir> -P check_layers.cmake")
endif()

# Operating system, devices, threads, clocks, files, LCM and the other I/O libraries.
set(os_header_regex
    "^(unistd\\.h|fcntl\\.h|sys/.*|linux/.*|termios\\.h|poll\\.h|pthread\\.h|signal\\.h|dirent\\.h|dlfcn\\.h|sched\\.h|time\\.h|stdio\\.h|lcm/.*|yaml-cpp/.*|sodium\\.h|systemd/.*|i2c/.*|spdlog/.*|fstream|cstdio|iostream|thread|mutex|condition_variable|chrono|ctime|filesystem|csignal)$")

file(READ "${ROOT}/docs/architecture.md" doc)
string(REGEX MATCH "\n## Layers[^\n]*\n.*" doc "${doc}")
string(REGEX REPLACE "\n## [^L].*" "" doc "${doc}")  # up to the next section
# A ';' in the text would split a row into two list elements (the second half would then read as
# a row of its own): the text's semicolons become ',' first, they never matter to the rules.
string(REPLACE ";" "," doc "${doc}")
string(REPLACE "\n" ";" rows "${doc}")
set(layers)
foreach(row IN LISTS rows)
  if(NOT row MATCHES "^\\| *`([a-z_]+)` *\\|")
    continue()
  endif()
  set(layer "${CMAKE_MATCH_1}")
  string(REGEX REPLACE "^.*\\|([^|]*)\\| *$" "\\1" may "${row}")
  string(REGEX MATCHALL "`[a-z_]+`" allowed "${may}")
  string(REPLACE "`" "" allowed "${allowed}")
  set(allowed_${layer} ${allowed})
  set(os_${layer} FALSE)
  if(may MATCHES "OS headers")
    set(os_${layer} TRUE)
  endif()
  list(APPEND layers ${layer})
endforeach()
if(NOT layers)
  message(FATAL_ERROR "${ROOT}/docs/architecture.md: no layer table in the \"## Layers\" section")
endif()

set(violations 0)
file(GLOB dirs RELATIVE "${ROOT}" "${ROOT}/src/*" "${ROOT}/include/adpilot/*")
foreach(dir IN LISTS dirs)
  if(IS_DIRECTORY "${ROOT}/${dir}")
    get_filename_component(name "${dir}" NAME)
    if(NOT name IN_LIST layers)
      message("${dir}: folder '${name}' is not a layer of docs/architecture.md's table")
      math(EXPR violations "${violations} + 1")
    endif()
  endif()
endforeach()

foreach(layer IN LISTS layers)
  file(GLOB_RECURSE files RELATIVE "${ROOT}" "${ROOT}/src/${layer}/*.cpp" "${ROOT}/src/${layer}/*.hpp"
       "${ROOT}/include/adpilot/${layer}/*.hpp")
  foreach(f IN LISTS files)
    # One list element per line, empty lines included (file(STRINGS) would drop them and shift
    # the line numbers); characters that CMake lists treat specially are neutralised first.
    file(READ "${ROOT}/${f}" text)
    string(REGEX REPLACE "[][;\\]" "_" text "${text}")
    string(REPLACE "\n" ";" lines "${text}")
    set(n 0)
    foreach(line IN LISTS lines)
      math(EXPR n "${n} + 1")
      if(line MATCHES "^[ \t]*#[ \t]*include[ \t]*\"adpilot/([a-z_]+)/")
        set(other "${CMAKE_MATCH_1}")
        set(shown "${allowed_${layer}}")
        if(NOT shown)
          set(shown "no other layer")
        endif()
        if(NOT other STREQUAL layer AND NOT other IN_LIST allowed_${layer})
          message("${f}:${n}: layer ${layer} includes ${other} (it may include: ${shown})")
          math(EXPR violations "${violations} + 1")
        endif()
      elseif(line MATCHES "^[ \t]*#[ \t]*include[ \t]*\"adpilot/[a-z_0-9]+_t\\.hpp\"")
        if(NOT layer STREQUAL "telemetry" AND NOT "telemetry" IN_LIST allowed_${layer})
          message("${f}:${n}: layer ${layer} includes an LCM type (only telemetry and the layers "
                  "that may include it)")
          math(EXPR violations "${violations} + 1")
        endif()
      elseif(line MATCHES "^[ \t]*#[ \t]*include[ \t]*<([^>]+)>")
        set(header "${CMAKE_MATCH_1}")
        if(NOT os_${layer} AND header MATCHES "${os_header_regex}")
          message("${f}:${n}: layer ${layer} includes <${header}> (no OS, I/O or file headers "
                  "in this layer)")
          math(EXPR violations "${violations} + 1")
        endif()
      endif()
    endforeach()
  endforeach()
endforeach()

list(LENGTH layers count)
if(violations GREATER 0)
  message(FATAL_ERROR "check_layers: ${violations} violation(s) of the layer rules of "
                      "docs/architecture.md")
endif()
message("check_layers: ${count} layers, no violation")
