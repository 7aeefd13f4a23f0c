# telemetry: LCM message schemas (lcm/*.lcm, package adpilot), C++ headers generated from them into
# the build tree at build time, an optional Java jar of the same types for lcm-spy, and the
# publisher / inbound / thread sources. Nothing generated is committed.
#
# LCM is found as a CMake package first (a source build >= 1.4, or the pip wheel through
# CMAKE_PREFIX_PATH), else through pkg-config plus lcm-gen (Debian / Ubuntu 1.3.1 packages, which
# need libglib2.0-dev for `pkg-config --libs lcm`).

find_package(lcm CONFIG QUIET)
set(adpilot_lcm_ns "${LCM_NAMESPACE}")  # "" in upstream builds; a source build may set "lcm::"
if(lcm_FOUND AND TARGET ${adpilot_lcm_ns}lcm AND TARGET ${adpilot_lcm_ns}lcm-gen)
  # Imported targets are directory-scoped; adpilot_telemetry's consumers live elsewhere.
  set_target_properties(${adpilot_lcm_ns}lcm ${adpilot_lcm_ns}lcm-gen
                        PROPERTIES IMPORTED_GLOBAL TRUE)
  set(ADPILOT_LCM_LINK ${adpilot_lcm_ns}lcm)  # the shared library, not lcm-static (lcm#617)
  # An executable target: add_custom_command resolves its path and depends on it.
  set(ADPILOT_LCM_GEN ${adpilot_lcm_ns}lcm-gen)
  set(ADPILOT_LCM_GEN_DEPENDS ${adpilot_lcm_ns}lcm-gen)
  set(adpilot_lcm_jar_default "")
  if(TARGET ${adpilot_lcm_ns}lcm-java)
    get_target_property(adpilot_lcm_jar_default ${adpilot_lcm_ns}lcm-java JAR_FILE)
  endif()
  message(STATUS "adpilot telemetry: LCM ${LCM_VERSION} from ${lcm_DIR}")
else()
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LCM QUIET IMPORTED_TARGET GLOBAL lcm)
  if(NOT LCM_FOUND)
    message(FATAL_ERROR
      "LCM not found: install liblcm-dev liblcm-bin libglib2.0-dev (tools/deps/lcm.txt; "
      "lcm.pc needs glib-2.0), or point CMAKE_PREFIX_PATH at an LCM >= 1.4 install "
      "with lcmConfig.cmake.")
  endif()
  if(CMAKE_CROSSCOMPILING)
    # lcm-gen runs on the build machine: the host's (liblcm-bin), not the target tree's, whose
    # prefix pkg-config reports inside the sysroot (cmake/aarch64-linux-gnu.cmake).
    find_program(ADPILOT_LCM_GEN_EXECUTABLE lcm-gen NO_CMAKE_FIND_ROOT_PATH)
  else()
    pkg_get_variable(adpilot_lcm_prefix lcm prefix)
    # Prefer the lcm-gen of the same installation over others on PATH (e.g. a pip wheel's).
    find_program(ADPILOT_LCM_GEN_EXECUTABLE lcm-gen HINTS "${adpilot_lcm_prefix}/bin")
  endif()
  if(NOT ADPILOT_LCM_GEN_EXECUTABLE)  # CMake 3.16 ignores REQUIRED on find_program
    message(FATAL_ERROR "lcm-gen not found: install liblcm-bin (tools/deps/lcm.txt)")
  endif()
  set(ADPILOT_LCM_LINK PkgConfig::LCM)
  set(ADPILOT_LCM_GEN "${ADPILOT_LCM_GEN_EXECUTABLE}")
  set(ADPILOT_LCM_GEN_DEPENDS "${ADPILOT_LCM_GEN_EXECUTABLE}")
  pkg_get_variable(adpilot_lcm_jar_default lcm-java classpath)
  message(STATUS "adpilot telemetry: LCM ${LCM_VERSION} via pkg-config, lcm-gen ${ADPILOT_LCM_GEN}")
endif()
set(ADPILOT_LCM_JAR "${adpilot_lcm_jar_default}" CACHE FILEPATH
    "lcm.jar to compile the Java types against (empty: no types jar)")
option(ADPILOT_LCM_TYPES_JAR "Build the Java types jar for lcm-spy when a JDK and lcm.jar exist" ON)

# One struct per file, file named after the struct, package adpilot: checked here so the output
# names below are right.
file(GLOB adpilot_lcm_schemas CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/lcm/*.lcm")
list(SORT adpilot_lcm_schemas)
set(adpilot_lcm_out "${CMAKE_CURRENT_BINARY_DIR}/lcmtypes")
set(adpilot_lcm_headers)
set(adpilot_lcm_java)
foreach(schema IN LISTS adpilot_lcm_schemas)
  get_filename_component(type "${schema}" NAME_WE)
  file(READ "${schema}" text)
  string(REGEX REPLACE "//[^\n]*" "" text "${text}")
  if(NOT text MATCHES "package[ \t\r\n]+adpilot[ \t\r\n]*;"
     OR NOT text MATCHES "struct[ \t\r\n]+${type}[ \t\r\n{]")
    message(FATAL_ERROR "${schema}: expected `package adpilot;` and `struct ${type}`")
  endif()
  set(hpp "${adpilot_lcm_out}/cpp/adpilot/${type}.hpp")
  set(java "${adpilot_lcm_out}/java/adpilot/${type}.java")
  add_custom_command(
    OUTPUT "${hpp}" "${java}"
    COMMAND ${ADPILOT_LCM_GEN} -x --cpp-std=c++11 --cpp-hpath "${adpilot_lcm_out}/cpp"
            -j --jpath "${adpilot_lcm_out}/java" "${schema}"
    DEPENDS "${schema}" ${ADPILOT_LCM_GEN_DEPENDS}
    COMMENT "lcm-gen ${type}"
    VERBATIM)
  list(APPEND adpilot_lcm_headers "${hpp}")
  list(APPEND adpilot_lcm_java "${java}")
endforeach()
add_custom_target(adpilot_lcmtypes_gen DEPENDS ${adpilot_lcm_headers} ${adpilot_lcm_java})

# HMAC-SHA256 for inbound authentication (auth.cpp, docs/authentication.md): libsodium from the
# distribution (tools/deps/crypto.txt).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM QUIET IMPORTED_TARGET GLOBAL libsodium)
if(NOT SODIUM_FOUND)
  message(FATAL_ERROR "libsodium not found: install libsodium-dev (tools/deps/crypto.txt)")
endif()
adpilot_add_layer(telemetry
  SOURCES auth.cpp config.cpp validate.cpp publisher.cpp inbound.cpp telemetry.cpp demo.cpp
  LAYERS math
  LIBS ${ADPILOT_LCM_LINK} PkgConfig::SODIUM Threads::Threads)
add_dependencies(adpilot_telemetry adpilot_lcmtypes_gen)
# Generated headers are SYSTEM: our warning flags do not apply to lcm-gen's code.
target_include_directories(adpilot_telemetry SYSTEM PUBLIC
                           $<BUILD_INTERFACE:${adpilot_lcm_out}/cpp>)

# The schema folder, for tools (tools/lcm/lcm2csv generates its Python types from it).
set(ADPILOT_LCM_SCHEMA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/lcm" CACHE INTERNAL "")

# Java types jar for lcm-spy: tools/spy puts it on the CLASSPATH. Built with `all` when possible.
if(ADPILOT_LCM_TYPES_JAR)
  find_package(Java 1.8 COMPONENTS Development QUIET)
  if(Java_Development_FOUND AND ADPILOT_LCM_JAR AND EXISTS "${ADPILOT_LCM_JAR}")
    include(UseJava)
    # Runs on the JRE of Ubuntu 20.04 (11) even when compiled with a newer JDK.
    if(Java_VERSION VERSION_GREATER_EQUAL 11)
      set(CMAKE_JAVA_COMPILE_FLAGS --release 11 -nowarn)
    endif()
    add_jar(adpilot_lcmtypes_jar SOURCES ${adpilot_lcm_java} INCLUDE_JARS "${ADPILOT_LCM_JAR}"
            OUTPUT_NAME adpilot_lcmtypes)
    add_dependencies(adpilot_lcmtypes_jar adpilot_lcmtypes_gen)
    message(STATUS "adpilot telemetry: lcm-spy types jar against ${ADPILOT_LCM_JAR}")
  else()
    message(STATUS "adpilot telemetry: no JDK or lcm.jar, skipping the lcm-spy types jar")
  endif()
endif()
