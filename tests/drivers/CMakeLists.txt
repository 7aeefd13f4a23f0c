# test_drivers: one executable for the drivers layer. Marvelmind tests are listed here; the PCA9685
# tests are added by pca9685.cmake with target_sources(test_drivers PRIVATE ...).
adpilot_add_test(test_drivers
  ${CMAKE_CURRENT_SOURCE_DIR}/crc16_modbus_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/marvelmind_test.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/pca9685.cmake OPTIONAL)
