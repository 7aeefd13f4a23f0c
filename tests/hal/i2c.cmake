# I2C tests, added to test_hal (included by tests/hal/CMakeLists.txt after adpilot_add_test).
target_sources(test_hal PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/i2c_bus_test.cpp
  ${CMAKE_CURRENT_LIST_DIR}/mock_pca9685_test.cpp)
