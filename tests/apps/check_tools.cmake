# ctest: every executable under tools/ answers --help (exit 0, some text) and --version
# ("<tool> (adpilot) <PROJECT_VERSION>"), found by listing tools/ rather than from a list here.
# tools/python is the exception: it is the interpreter's wrapper, its --version is Python's.
#   cmake -DROOT=<source dir> -DVERSION=<project version> -P check_tools.cmake
file(GLOB_RECURSE candidates LIST_DIRECTORIES false "${ROOT}/tools/*")
set(checked 0)
set(failures "")
foreach(tool IN LISTS candidates)
  if(NOT IS_DIRECTORY "${tool}" AND NOT tool MATCHES "/tools/python$"
     AND NOT tool MATCHES "\\.(py|sh|txt|md|cfg|xml|yaml)$")
    execute_process(COMMAND test -x "${tool}" RESULT_VARIABLE not_executable)
    if(not_executable EQUAL 0)
      get_filename_component(name "${tool}" NAME)
      execute_process(COMMAND "${tool}" --version RESULT_VARIABLE rc OUTPUT_VARIABLE out
                      ERROR_VARIABLE err)
      if(NOT rc EQUAL 0 OR NOT out STREQUAL "${name} (adpilot) ${VERSION}\n")
        string(APPEND failures "  ${tool} --version: exit ${rc}, printed '${out}${err}'\n")
      endif()
      execute_process(COMMAND "${tool}" --help RESULT_VARIABLE rc OUTPUT_VARIABLE out
                      ERROR_VARIABLE err)
      if(NOT rc EQUAL 0 OR out STREQUAL "")
        string(APPEND failures "  ${tool} --help: exit ${rc}, printed '${out}${err}'\n")
      endif()
      math(EXPR checked "${checked} + 1")
    endif()
  endif()
endforeach()
if(checked LESS 10)
  message(FATAL_ERROR "only ${checked} tools found under ${ROOT}/tools")
endif()
if(failures)
  message(FATAL_ERROR "tools without a working --help or --version:\n${failures}")
endif()
message(STATUS "${checked} tools answer --help and --version")
