# follow: car-following geometry (39)–(43), phase-one feedforward, phase-two policy iteration
# (Algorithm 6), the follower controller and the closed-loop simulator of §2.5.
target_sources(adpilot_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/basis.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/controller.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/feedforward.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/geometry.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/path.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/policy_iteration.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/simulation.cpp)
