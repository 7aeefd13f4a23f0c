# PCA9685 part of the drivers layer (included by src/drivers/CMakeLists.txt).
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_LIST_DIR}/pca9685.cpp)
