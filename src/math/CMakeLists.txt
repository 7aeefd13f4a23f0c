# math: Kronecker features, Lyapunov solve, model-based policy iteration, DARE, spectral radius.
adpilot_add_layer(math SOURCES lqr.cpp partial_state_gain.cpp state_reconstruction.cpp LIBS Eigen3::Eigen)
