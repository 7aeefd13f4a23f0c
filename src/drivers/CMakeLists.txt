# drivers: chip and protocol drivers on top of the hal interfaces.
# Marvelmind files are listed here; the PCA9685 files live in pca9685.cmake (owned separately).
target_sources(adpilot_core PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/crc16_modbus.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/marvelmind.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/pca9685.cmake OPTIONAL)
