# estimation: the Kalman filter from Marvelmind fixes and the gyro to the lateral error state.
adpilot_add_layer(estimation SOURCES lateral_observer.cpp pose_filter.cpp LAYERS math)
