# test_hal: one executable for the hal layer. Serial / joystick tests are listed here; the I2C
# tests are added by i2c.cmake with target_sources(test_hal PRIVATE ...).
adpilot_add_test(test_hal
  ${CMAKE_CURRENT_SOURCE_DIR}/byte_stream_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/joystick_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/serial_port_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/pty_test.cpp)
# openpty() lives in libutil (part of glibc >= 2.34, a separate library on focal's 2.31).
target_link_libraries(test_hal PRIVATE util)
include(${CMAKE_CURRENT_SOURCE_DIR}/i2c.cmake OPTIONAL)
