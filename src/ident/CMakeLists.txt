# ident: output-error identification of the lateral model from a raw window, RTS smoother, the
# gain learned from a window.
adpilot_add_layer(ident SOURCES raw_window.cpp output_error_window.cpp output_error.cpp window_learning.cpp
                                window_learning_servo.cpp
                  LAYERS math model adp)
