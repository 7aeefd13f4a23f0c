# I2C part of the hal layer (included by src/hal/CMakeLists.txt): the I2cBus interface, the Linux
# i2c-dev backend on libi2c, and the PCA9685 register-file mock.
# libi2c: i2c-tools >= 4.0 (Debian/Ubuntu package libi2c-dev); no CMake/pkg-config file ships with
# it, so find it by hand (PLATFORMS.md).
find_path(ADPILOT_I2C_INCLUDE_DIR NAMES i2c/smbus.h)
find_library(ADPILOT_I2C_LIBRARY NAMES i2c)
if(NOT ADPILOT_I2C_INCLUDE_DIR OR NOT ADPILOT_I2C_LIBRARY)
  message(FATAL_ERROR "libi2c not found (<i2c/smbus.h>, libi2c.so): install libi2c-dev "
                      "(i2c-tools >= 4.0), e.g. tools/install-deps")
endif()
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/i2c_bus.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/linux_i2c_bus.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/device_lock.cpp
  ${CMAKE_CURRENT_LIST_DIR}/mock/mock_pca9685.cpp)
target_include_directories(adpilot_core PRIVATE ${ADPILOT_I2C_INCLUDE_DIR})
target_link_libraries(adpilot_core PUBLIC ${ADPILOT_I2C_LIBRARY})
