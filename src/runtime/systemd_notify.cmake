# systemd notifications for adpilotd (issue 5 item 7): libsystemd through pkg-config
# (libsystemd-dev, tools/deps/systemd.txt; 252 on Debian 12, 245 on Ubuntu 20.04).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD QUIET IMPORTED_TARGET GLOBAL libsystemd)
if(NOT SYSTEMD_FOUND)
  message(FATAL_ERROR "libsystemd not found through pkg-config: install libsystemd-dev "
                      "(tools/deps/systemd.txt)")
endif()
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_LIST_DIR}/systemd_notify.cpp)
# PRIVATE: no systemd header appears in adpilot's public headers; a static library still passes
# the link dependency on to its users.
target_link_libraries(adpilot_core PRIVATE PkgConfig::SYSTEMD)
