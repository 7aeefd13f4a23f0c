# systemd integration tests (issue 5 item 7): the notifier, and the install tree of
# cmake/install.cmake (tests/daemon/check_install.sh).
adpilot_add_test(test_systemd_notify test_systemd_notify.cpp)
set(adpilot_install_test_args "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}" $<TARGET_FILE:adpilot>)
if(TARGET adpilotd)
  list(APPEND adpilot_install_test_args $<TARGET_FILE:adpilotd>)
endif()
add_test(NAME check_install
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh ${adpilot_install_test_args})
set_tests_properties(check_install PROPERTIES TIMEOUT 120)
