target_sources(adpilot_core PRIVATE yaml_reader.cpp sim_config.cpp sample_csv.cpp
                                   daemon_config.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/daemon_parts.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/systemd_notify.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/daemon.cmake)
# The platoon follower (issue 7 item 5).
include(${CMAKE_CURRENT_SOURCE_DIR}/platoon.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/stop_path.cmake)
