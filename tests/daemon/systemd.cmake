# systemd integration tests (issue 5 item 7): the notifier, and the install tree of
# cmake/install.cmake (tests/daemon/check_install.sh).
adpilot_add_test(test_systemd_notify test_systemd_notify.cpp)
