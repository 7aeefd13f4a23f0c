# PCA9685 tests, added to test_drivers (included by tests/drivers/CMakeLists.txt after
# adpilot_add_test).
target_sources(test_drivers PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/pca9685_conversions_test.cpp
  ${CMAKE_CURRENT_LIST_DIR}/pca9685_driver_test.cpp)
