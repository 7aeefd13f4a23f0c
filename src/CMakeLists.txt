# Each layer adds its sources to adpilot_core from src/<layer>/CMakeLists.txt.
# Order follows the layering of ARCHITECTURE.md (a layer only uses those before it).
foreach(layer math model adp ident follow safety estimation actuation hal drivers telemetry sim runtime)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt")
    add_subdirectory(${layer})
  endif()
endforeach()
