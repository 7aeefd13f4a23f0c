# hal: hardware interfaces (byte stream, joystick, ...), Linux backends in linux/, fakes in mock/.
# Serial / joystick files are listed here; the I2C files live in i2c.cmake (owned separately).
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/byte_stream.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/joystick.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/linux/joystick_device.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/linux/serial_port.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/linux/pty.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/i2c.cmake OPTIONAL)
