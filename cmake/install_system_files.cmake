# Runs inside `cmake --install` (install(SCRIPT) from cmake/install.cmake): installs
# config/adpilotd.service with its /usr/local/bin and /etc/adpilot paths replaced by the
# install-time locations, and config/adpilot.yaml into <sysconfdir>/adpilot unless one exists.
# file(INSTALL) adds $DESTDIR itself and records the files in install_manifest.txt.

function(adpilot_absolute out dir)
  if(IS_ABSOLUTE "${dir}")
    set(${out} "${dir}" PARENT_SCOPE)
  else()
    set(${out} "${CMAKE_INSTALL_PREFIX}/${dir}" PARENT_SCOPE)
  endif()
endfunction()

adpilot_absolute(unit_dir "${ADPILOT_UNIT_DIR}")
adpilot_absolute(bin_dir "${ADPILOT_BIN_DIR}")
adpilot_absolute(sysconf_dir "${ADPILOT_SYSCONF_DIR}")

file(READ "${ADPILOT_UNIT_SOURCE}" unit)
string(REPLACE "/usr/local/bin/" "${bin_dir}/" unit "${unit}")
string(REPLACE "/etc/adpilot/" "${sysconf_dir}/adpilot/" unit "${unit}")
file(MAKE_DIRECTORY "${ADPILOT_STAGING}")
file(WRITE "${ADPILOT_STAGING}/adpilotd.service" "${unit}")
file(INSTALL "${ADPILOT_STAGING}/adpilotd.service" DESTINATION "${unit_dir}"
     FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)

if(NOT EXISTS "${ADPILOT_CONFIG_SOURCE}")
  message(STATUS "No ${ADPILOT_CONFIG_SOURCE} in this source tree: no configuration installed")
elseif(EXISTS "$ENV{DESTDIR}${sysconf_dir}/adpilot/adpilot.yaml")
  message(STATUS "Keeping: $ENV{DESTDIR}${sysconf_dir}/adpilot/adpilot.yaml (not overwritten)")
else()
  file(INSTALL "${ADPILOT_CONFIG_SOURCE}" DESTINATION "${sysconf_dir}/adpilot"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
endif()
